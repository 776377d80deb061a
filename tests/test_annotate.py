"""The auto-labelling on scripted robot motions in preset scenes (no human data)."""

from __future__ import annotations

import numpy as np
import pytest

from wmlabel.annotate import AnnotateConfig, annotate, parent_path, summarize
from wmlabel.errors import InputError
from wmlabel.geometry import min_duration
from wmlabel.motion import load_labels, save_labels
from wmlabel.testing.scripted import lean_motion, lie_motion, scripted_scene, sit_motion, stand_motion, without_scene

LEGS = [
    f"{s}_{j}"
    for s in ("left", "right")
    for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
]
ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")


def _target(labels, names, frames):
    idx = [labels.motion.joint_names.index(n) for n in names]
    return labels.wm_target[np.ix_(frames, idx)]


@pytest.fixture(scope="module")
def sit(g1):
    return sit_motion(g1, 0.25)


@pytest.fixture(scope="module")
def sit_load(g1, sit):
    return annotate(sit, g1, scripted_scene(sit), AnnotateConfig(support_rule="load"))


def test_standing_still_has_no_interval_and_every_joint_active(g1):
    m = stand_motion(g1, 2.0)
    lab = annotate(m, g1, scripted_scene(m))
    assert not lab.weightless_interval.any()
    assert np.all(lab.wm_target == 1.0)
    assert lab.com_in_support.all()
    assert all(set(b) == set(g1.foot_bodies) for b in lab.contact_bodies)
    assert all(len(h) >= 3 for h in lab.support_polygon_xy_m)
    assert lab.metadata["summary"]["interval_start_frame"] is None


def test_sitting_interval_starts_when_pelvis_reaches_seat_with_com_behind_feet(g1, sit, sit_load):
    lab = sit_load
    segs = lab.metadata["summary"]["segments"]
    assert len(segs) == 1
    start, end = segs[0]
    touch_frame = round(sit.metadata["scripted"]["touch_s"] * sit.fps)
    assert abs(start - touch_frame) <= 3
    assert end == sit.num_frames - 1
    # the CoM is behind the heels (outside S(t), on its -x side) when the interval begins
    heel_x = lab.support_polygon_xy_m[start][:, 0].min()
    assert lab.com_pos_m[start, 0] < heel_x
    assert {"pelvis", "left_hip_roll_link", "right_hip_roll_link"} & set(lab.contact_bodies[start])
    # before the pelvis reaches the seat there is no interval even though the CoM is already behind
    behind = np.flatnonzero(~lab.com_in_support[:start])
    assert len(behind) > 5 and not lab.weightless_interval[:start].any()


def test_sitting_load_rule_relaxes_legs_and_waist_roll_pitch_keeps_waist_yaw(sit_load):
    lab = sit_load
    inside = np.flatnonzero(lab.weightless_interval)
    assert np.all(_target(lab, LEGS, inside) == 0.0)
    assert np.all(_target(lab, ["waist_roll", "waist_pitch"], inside) == 0.0)
    assert np.all(_target(lab, ["waist_yaw"], inside) == 1.0)
    # the feet touch the floor but carry too little of the load to count
    for foot in ("left_ankle_roll_link", "right_ankle_roll_link"):
        assert all(foot in lab.contact_bodies[t] for t in inside)
        assert not any(foot in lab.supporting_bodies[t] for t in inside)
    s = lab.metadata["summary"]
    assert set(LEGS) <= set(s["joints_ever_weightless"]) and "waist_yaw" not in s["joints_ever_weightless"]


def test_sitting_contact_rule_keeps_legs_active(g1, sit, sit_load):
    lab = annotate(sit, g1, scripted_scene(sit), AnnotateConfig(support_rule="contact"))
    inside = np.flatnonzero(lab.weightless_interval)
    assert np.array_equal(inside, np.flatnonzero(sit_load.weightless_interval))  # the rule changes A(t), not I
    assert np.all(_target(lab, LEGS, inside) == 1.0)
    assert np.all(_target(lab, ["waist_roll", "waist_pitch"], inside) == 0.0)


def test_load_threshold_decides_whether_resting_feet_support(g1, sit, sit_load):
    from wmlabel.annotate.pipeline import leg_mass_share

    # default: a foot supports above its own leg's mass share + 10 % of the body weight
    used = sit_load.metadata["params"]["load_share_threshold_used"]
    assert np.isclose(used["left_ankle_roll_link"], leg_mass_share(g1, "left_ankle_roll_link") + 0.10)
    # seated, each foot carries ~15 % of the weight: below the default, above a 10 % threshold
    low = annotate(sit, g1, scripted_scene(sit), AnnotateConfig(load_share_threshold=0.10))
    inside = np.flatnonzero(low.weightless_interval)
    assert np.all(_target(low, LEGS, inside[-10:]) == 1.0)
    high = annotate(sit, g1, scripted_scene(sit), AnnotateConfig(load_share_threshold=0.20))
    assert np.all(_target(high, LEGS, inside[-10:]) == 0.0)


def test_sitting_with_the_chair_removed_has_no_interval(g1, sit):
    m = without_scene(sit)
    lab = annotate(m, g1, scripted_scene(m))
    assert not lab.weightless_interval.any()
    assert np.all(lab.wm_target == 1.0)
    assert (~lab.com_in_support).sum() > 10  # the CoM still leaves the feet: contact is what is missing


def test_elbow_lean_on_one_leg(g1):
    m = lean_motion(g1, side="left", foot_raise_m=0.2)
    lab = annotate(m, g1, scripted_scene(m))
    segs = lab.metadata["summary"]["segments"]
    assert len(segs) == 1
    held = np.arange(segs[0][0], segs[0][1] + 1)[-20:]  # the held lean
    assert all("left_elbow_link" in lab.contact_bodies[t] for t in held)
    assert all("right_ankle_roll_link" not in lab.contact_bodies[t] for t in held)
    active = ["waist_yaw", "waist_roll", "waist_pitch"] + [f"left_{j}" for j in ARM] + LEGS[:6]
    weightless = [f"right_{j}" for j in ARM] + LEGS[6:]
    assert np.all(_target(lab, active, held) == 1.0)
    assert np.all(_target(lab, weightless, held) == 0.0)
    # the CoM is beyond the stance foot toward the wall
    for t in held:
        assert lab.com_pos_m[t, 1] > lab.support_polygon_xy_m[t][:, 1].max()


def test_lying_back_waist_relaxes_until_the_back_touches(g1):
    m = lie_motion(g1, 45.0)
    lab = annotate(m, g1, scripted_scene(m))
    inside = lab.weightless_interval
    back = np.array(["torso_link" in b for b in lab.contact_bodies])
    pelvis_only = inside & ~back & np.array(["pelvis" in b for b in lab.contact_bodies])
    back_on = inside & back
    assert pelvis_only.sum() > 10 and back_on.sum() > 10
    assert np.all(_target(lab, ["waist_roll", "waist_pitch"], np.flatnonzero(pelvis_only)) == 0.0)
    assert np.all(_target(lab, ["waist_roll", "waist_pitch"], np.flatnonzero(back_on)) == 1.0)
    # back contact starts after the pelvis phase
    assert np.flatnonzero(back_on)[0] > np.flatnonzero(pelvis_only)[0]


def test_parent_path_follows_the_reference_reading(g1):
    assert parent_path(g1, "pelvis") == []
    assert parent_path(g1, "left_ankle_roll_link") == [
        "left_ankle_roll",
        "left_ankle_pitch",
        "left_knee",
        "left_hip_yaw",
        "left_hip_roll",
        "left_hip_pitch",
        "waist_yaw",
    ]
    assert parent_path(g1, "left_elbow_link") == [
        "left_elbow",
        "left_shoulder_yaw",
        "left_shoulder_roll",
        "left_shoulder_pitch",
        "waist_pitch",
        "waist_roll",
        "waist_yaw",
    ]
    assert parent_path(g1, "torso_link") == ["waist_pitch", "waist_roll", "waist_yaw"]


def test_flicker_filter_removes_short_runs_and_fills_short_gaps():
    col = np.zeros(30, dtype=bool)
    col[2:4] = True  # 2-frame flicker: removed
    col[10:20] = True
    col[21:28] = True  # 1-frame gap at 20: filled
    out = min_duration(col[:, None], 5)[:, 0]
    assert not out[:10].any()
    assert out[10:28].all() and not out[28:].any()


def test_min_contact_duration_longer_than_every_contact_removes_them(g1, sit):
    # keep only a 3-frame dip of the pelvis onto the seat: too short to count
    seat = scripted_scene(sit)
    lab_short = annotate(sit, g1, seat, AnnotateConfig(min_contact_duration_s=10.0))
    assert not lab_short.weightless_interval.any()


def test_labels_round_trip_and_metadata(tmp_path, g1, sit, sit_load):
    path = save_labels(sit_load, tmp_path / "sit.parquet")
    back = load_labels(path)
    assert np.array_equal(back.weightless_interval, sit_load.weightless_interval)
    assert np.array_equal(back.wm_target, sit_load.wm_target)
    assert back.metadata["scene"] == scripted_scene(sit).to_dict()
    assert back.metadata["params"]["support_rule"] == "load"
    assert back.metadata["summary"] == summarize(sit_load)
    assert back.motion.metadata["stage_history"][-1]["stage"] == "annotate"
    for pts, nrm, names in zip(back.contact_points_m, back.contact_normals, back.contact_point_bodies):
        assert len(pts) == len(nrm) == len(names)
        if len(nrm):
            assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-5)


def test_mismatched_robot_and_bad_values_are_refused(g1, g1_29):
    m = stand_motion(g1_29, 0.2)
    with pytest.raises(InputError, match="g1_29dof"):
        annotate(m, g1, scripted_scene(m))
    bad = stand_motion(g1, 0.2)
    bad.dof_pos_rad[3, 2] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        annotate(bad, g1, scripted_scene(bad))
    with pytest.raises(InputError, match="support_rule"):
        AnnotateConfig(support_rule="magic")


def test_human_frame_scene_is_mapped_with_the_recorded_retarget_scale(g1, sit, sit_load):
    from wmlabel.scene.mapping import scale_scene

    robot_chair = scripted_scene(sit)
    human_chair = scale_scene(robot_chair, 1 / 0.8, 1 / 0.9)
    human_chair.frame = "human"
    m = sit.replace(metadata={**sit.metadata, "retarget": {"scale": {"root_xy": 0.8, "root_z": 0.9}}})
    lab = annotate(m, g1, human_chair)
    assert lab.metadata["scene"]["frame"] == "robot"
    assert np.isclose(lab.metadata["scene"]["boxes"][0]["center_m"][2], robot_chair.boxes[0].center_m[2])
    assert np.array_equal(lab.weightless_interval, sit_load.weightless_interval)
    with pytest.raises(InputError, match="retarget scale"):
        annotate(sit, g1, human_chair)
