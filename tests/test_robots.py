from __future__ import annotations

import re
import textwrap

import mujoco
import pytest
from conftest import SHARED_REFERENCE

from wmlabel.errors import InputError
from wmlabel.robots import get_profile, register_profile

REFERENCE_23 = [
    "left_hip_pitch",
    "left_hip_roll",
    "left_hip_yaw",
    "left_knee",
    "left_ankle_pitch",
    "left_ankle_roll",
    "right_hip_pitch",
    "right_hip_roll",
    "right_hip_yaw",
    "right_knee",
    "right_ankle_pitch",
    "right_ankle_roll",
    "waist_yaw",
    "waist_roll",
    "waist_pitch",
    "left_shoulder_pitch",
    "left_shoulder_roll",
    "left_shoulder_yaw",
    "left_elbow",
    "right_shoulder_pitch",
    "right_shoulder_roll",
    "right_shoulder_yaw",
    "right_elbow",
]


def test_joint_counts_and_order(g1, g1_29):
    assert g1.num_dof == 23 and g1_29.num_dof == 29
    assert list(g1.joint_names) == REFERENCE_23
    assert g1.model.nq == 7 + 23 and g1_29.model.nq == 7 + 29
    assert g1.model.nu == 23 and g1_29.model.nu == 29
    # actuator i of the profile drives joint i
    for i, j in enumerate(g1.joint_names):
        assert g1.model.joint(int(g1.model.actuator_trnid[g1.actuator_ids[i], 0])).name == j


def test_total_mass(g1, g1_29):
    assert g1.total_mass_kg == pytest.approx(33.3, abs=0.1)
    assert g1_29.total_mass_kg == pytest.approx(33.3, abs=0.1)


def _reference_ranges() -> dict[str, tuple[float, float]]:
    path = SHARED_REFERENCE / "g1_29dof_reference.xml"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    out = {}
    for name, rng in re.findall(r'<joint name="(\w+)_joint" axis="[^"]*" range="([^"]*)"', path.read_text()):
        lo, hi = map(float, rng.split())
        out[name] = (lo, hi)
    return out


def test_ranges_equal_reference(g1, g1_29):
    ref = _reference_ranges()
    assert len(ref) == 29
    for profile in (g1, g1_29):
        for name, (lo, hi) in zip(profile.joint_names, profile.joint_limits_rad):
            assert (lo, hi) == pytest.approx(ref[name], abs=1e-9), name


def _lowest_sole_z(profile, qpos):
    d = mujoco.MjData(profile.model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(profile.model, d)
    zs = []
    for g in profile.sole_geoms:
        gid = profile.model.geom(g).id
        zs.append(d.geom_xpos[gid][2] - profile.model.geom_size[gid][0])
    return min(zs), max(zs)


def test_default_pose_soles_on_ground(g1, g1_29):
    for profile in (g1, g1_29):
        lo, hi = _lowest_sole_z(profile, profile.default_qpos())
        assert abs(lo) < 0.01 and abs(hi) < 0.01


def test_tree_paths(g1):
    assert g1.tree_path("left_elbow", "waist_yaw") == [
        "left_elbow",
        "left_shoulder_yaw",
        "left_shoulder_roll",
        "left_shoulder_pitch",
        "waist_pitch",
        "waist_roll",
        "waist_yaw",
    ]
    assert g1.tree_path("left_ankle_roll", "waist_yaw") == [
        "left_ankle_roll",
        "left_ankle_pitch",
        "left_knee",
        "left_hip_yaw",
        "left_hip_roll",
        "left_hip_pitch",
        "waist_yaw",
    ]
    assert g1.joint_parent["waist_yaw"] is None and g1.joint_parent["left_hip_pitch"] is None
    assert g1.joint_of_body("pelvis") is None
    # locked wrists: the hand body moves with the elbow in the 23-DOF profile
    assert g1.joint_of_body("left_wrist_yaw_link") == "left_elbow"


def test_gains_from_motor_table(g1):
    i = {n: k for k, n in enumerate(g1.joint_names)}
    assert g1.kp_nm_rad[i["left_hip_pitch"]] == pytest.approx(40.18, abs=0.01)
    assert g1.kp_nm_rad[i["left_knee"]] == pytest.approx(99.10, abs=0.01)
    assert g1.kd_nm_s_rad[i["left_elbow"]] == pytest.approx(0.9072, abs=1e-3)
    # ankles are two 5020s through a linkage: twice the gains and effort
    assert g1.kp_nm_rad[i["left_ankle_pitch"]] == pytest.approx(2 * 14.25, abs=0.02)
    assert g1.effort_limit_nm[i["waist_roll"]] == 50.0
    assert g1.effort_limit_nm[i["left_knee"]] == 139.0


def test_feet_and_contact_bodies(g1):
    assert g1.foot_bodies == ("left_ankle_roll_link", "right_ankle_roll_link")
    assert len(g1.sole_geoms) == 14
    assert {"pelvis", "torso_link", "left_elbow_link"} <= set(g1.contact_bodies)


def test_user_profile_registration(tmp_path):
    xml = tmp_path / "arm.xml"
    xml.write_text(
        textwrap.dedent("""
        <mujoco><worldbody><body name="base" pos="0 0 1"><freejoint/><geom type="sphere" size="0.1"/>
          <body name="upper"><joint name="shoulder" axis="0 1 0" range="-1 1"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03"/>
            <body name="foot" pos="0 0 -0.3"><joint name="ankle" axis="0 1 0" range="-0.5 0.5"/>
              <geom name="sole" type="sphere" size="0.02"/></body>
          </body></body></worldbody></mujoco>""")
    )
    toml = tmp_path / "arm.toml"
    toml.write_text(
        textwrap.dedent("""
        name = "toy"
        mjcf = "arm.xml"
        joint_order = ["ankle", "shoulder"]
        waist_joint = "shoulder"
        root_body = "base"
        [feet.only]
        body = "foot"
        sole_geoms = ["sole"]
    """)
    )
    p = register_profile(toml)
    assert get_profile("toy") is p
    assert list(p.joint_names) == ["ankle", "shoulder"]
    assert p.qpos_adr.tolist() == [8, 7]
    assert p.tree_path("ankle", "shoulder") == ["ankle", "shoulder"]
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.read_text().replace('["ankle", "shoulder"]', '["ankle", "elbow"]'))
    with pytest.raises(InputError, match="bad.toml: joint_order does not match"):
        register_profile(bad)


def test_unknown_profile():
    with pytest.raises(InputError, match="unknown robot profile"):
        get_profile("nope")
