"""Export to / import from mjlab-npz, holosoma-npz, gmr-pkl and csv: round trips, file layouts, bad input."""

from __future__ import annotations

import pickle
import warnings

import mujoco
import numpy as np
import pytest
from conftest import standing_motion
from typer.testing import CliRunner

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.interop import EXTENSIONS, FORMATS, InteropWarning, export_motion, import_motion
from wmlabel.interop.common import angular_velocity_world, body_poses, mjcf_joint_order
from wmlabel.log import WeightlessWarning
from wmlabel.motion import RobotMotion, load_robot_motion, save_robot_motion

FPS = 50.0


def _moving(profile, T=80, clip_id="walk"):
    """A motion that exercises every channel: joints swing inside their limits, the root travels,
    turns past 180 degrees (the quaternion changes hemisphere) and tilts."""
    t = np.arange(T) / FPS
    lo, hi = profile.joint_limits_rad.T
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    phase = np.linspace(0, 2 * np.pi, profile.num_dof, endpoint=False)
    dof = mid + 0.4 * half * np.sin(2 * np.pi * 0.8 * t[:, None] + phase)
    root = np.stack([0.5 * t, 0.1 * np.sin(t), 0.76 + 0.02 * np.cos(3 * t)], axis=1)
    quat = rot.quat_continuous(rot.quat_from_rotvec(np.stack([0.1 * np.sin(2 * t), 0.05 * t, 2.5 * t], axis=1)))
    m = standing_motion(profile, T, FPS, clip_id)
    return m.replace(root_pos_m=root, root_quat_wxyz=quat, dof_pos_rad=dof, dof_vel_rad_s=None)


def _stored(motion: RobotMotion, tmp_path) -> RobotMotion:
    """The motion as a robot_motion file holds it (float32)."""
    return load_robot_motion(save_robot_motion(motion, wds.clip_path(tmp_path / "ds", motion.clip_id)))


def _assert_same(a: RobotMotion, b: RobotMotion, vel_atol=1e-4):
    assert (a.clip_id, a.fps, a.robot, list(a.joint_names)) == (b.clip_id, b.fps, b.robot, list(b.joint_names))
    assert a.num_frames == b.num_frames
    np.testing.assert_allclose(a.root_pos_m, b.root_pos_m, atol=1e-6)
    np.testing.assert_allclose(a.dof_pos_rad, b.dof_pos_rad, atol=1e-6)
    # same rotation, same hemisphere frame by frame
    np.testing.assert_allclose(a.root_quat_wxyz, b.root_quat_wxyz, atol=1e-6)
    np.testing.assert_allclose(a.dof_vel_rad_s, b.dof_vel_rad_s, atol=vel_atol)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("profile_name", ["g1_23dof", "g1_29dof"])
def test_round_trip_loses_nothing(fmt, profile_name, tmp_path, request):
    profile = request.getfixturevalue("g1" if profile_name == "g1_23dof" else "g1_29")
    motion = _stored(_moving(profile), tmp_path)
    path = export_motion(motion, profile, fmt, tmp_path / f"walk{EXTENSIONS[fmt]}")
    with warnings.catch_warnings():
        warnings.simplefilter("error", InteropWarning)  # a clean round trip warns about nothing
        back = import_motion(path, fmt, profile)
    _assert_same(motion, back)
    assert back.metadata["stage_history"][-1]["stage"] == "import"
    assert back.metadata["source"] == motion.metadata["source"] or fmt == "csv"
    save_robot_motion(back, tmp_path / "back.parquet")  # a valid robot_motion


def test_mjlab_npz_loads_with_plain_numpy(g1, tmp_path):
    motion = _stored(_moving(g1, T=40), tmp_path)
    path = export_motion(motion, g1, "mjlab-npz", tmp_path / "m.npz")
    data = np.load(path)  # no allow_pickle needed
    m = g1.model
    T, D, B = 40, g1.num_dof, m.nbody - 1
    shapes = {k: data[k].shape for k in data.files}
    assert shapes["fps"] == (1,) and float(data["fps"][0]) == FPS
    assert shapes["joint_pos"] == shapes["joint_vel"] == (T, D)
    assert shapes["body_pos_w"] == shapes["body_lin_vel_w"] == shapes["body_ang_vel_w"] == (T, B, 3)
    assert shapes["body_quat_w"] == (T, B, 4)
    assert all(data[k].dtype == np.float32 for k in ("joint_pos", "body_pos_w", "body_quat_w", "body_lin_vel_w"))
    # Bodies: MuJoCo's depth-first order = body ids 1.., and that order is in the file.
    assert list(data["body_names"]) == [m.body(i).name for i in range(1, m.nbody)]
    assert all(m.body_parentid[i] < i for i in range(1, m.nbody))
    assert data["body_names"][0] == "pelvis"
    # Joints: MuJoCo qpos order, named as the robot's MJCF names them (``_joint`` suffix).
    names = [n.removesuffix("_joint") for n in data["joint_names"]]
    assert list(data["joint_names"]) == [n + "_joint" for n in names]
    assert names == sorted(g1.joint_names, key=lambda n: m.joint(n).qposadr[0])
    # Poses agree with MuJoCo's forward kinematics, quaternions wxyz.
    d = mujoco.MjData(m)
    for t in (0, 17, 39):
        d.qpos[:] = g1.qpos_from(motion.root_pos_m[t], motion.root_quat_wxyz[t], motion.dof_pos_rad[t])
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(data["body_pos_w"][t], d.xpos[1:], atol=1e-5)
        q = data["body_quat_w"][t]
        np.testing.assert_allclose(np.abs(np.sum(q * d.xquat[1:], axis=1)), 1.0, atol=1e-5)
        np.testing.assert_allclose(
            data["joint_pos"][t], [motion.dof_pos_rad[t, g1.joint_names.index(n)] for n in names], atol=1e-6
        )
    np.testing.assert_allclose(data["body_pos_w"][:, 0], motion.root_pos_m, atol=1e-6)
    np.testing.assert_allclose(data["body_quat_w"][:, 0], motion.root_quat_wxyz, atol=1e-6)


@pytest.mark.parametrize("profile_name", ["g1_23dof", "g1_29dof"])
def test_body_poses_are_mujoco_kinematics_frame_by_frame(profile_name, request):
    """The replay gives, bit for bit, what a direct mj_kinematics loop gives: xpos and xquat of bodies 1.., the
    quaternions made continuous in time (same sign as MuJoCo's in the first frame)."""
    profile = request.getfixturevalue("g1" if profile_name == "g1_23dof" else "g1_29")
    motion = _moving(profile, T=120)
    m = profile.model
    d = mujoco.MjData(m)
    want_pos, want_quat = np.empty((120, m.nbody - 1, 3)), np.empty((120, m.nbody - 1, 4))
    for t in range(120):
        d.qpos[:] = profile.qpos_from(motion.root_pos_m[t], motion.root_quat_wxyz[t], motion.dof_pos_rad[t])
        mujoco.mj_kinematics(m, d)
        want_pos[t], want_quat[t] = d.xpos[1:], d.xquat[1:]
    pos, quat = body_poses(motion, profile)
    np.testing.assert_array_equal(pos, want_pos)
    np.testing.assert_array_equal(quat, rot.quat_continuous(want_quat))
    np.testing.assert_array_equal(quat[0], want_quat[0])
    assert np.all(np.sum(quat[1:] * quat[:-1], axis=-1) > 0)  # the root turns past 180 degrees: kept continuous


def test_mjlab_npz_velocities_match_finite_differences_and_mujoco(g1, tmp_path):
    motion = _stored(_moving(g1, T=60), tmp_path)
    data = np.load(export_motion(motion, g1, "mjlab-npz", tmp_path / "m.npz"))
    pos, quat = data["body_pos_w"].astype(np.float64), data["body_quat_w"].astype(np.float64)
    lin, ang = data["body_lin_vel_w"], data["body_ang_vel_w"]
    dt = 1.0 / FPS
    # linear: central differences of the written positions
    np.testing.assert_allclose(lin[1:-1], (pos[2:] - pos[:-2]) / (2 * dt), atol=2e-4)
    # angular (world axes): integrating it over one frame carries each body to the next orientation
    inner = slice(1, -1)
    half = rot.quat_mul(rot.quat_from_rotvec(ang[inner] * dt), quat[inner])
    np.testing.assert_allclose(np.abs(np.sum(half * quat[2:], axis=-1)), 1.0, atol=2e-4)
    # and both agree with MuJoCo's own body velocities for qvel from differences of qpos
    m, d = g1.model, mujoco.MjData(g1.model)
    qpos = g1.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    t = 30
    qvel = np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, qvel, 2 * dt, qpos[t - 1], qpos[t + 1])
    d.qpos[:], d.qvel[:] = qpos[t], qvel
    mujoco.mj_forward(m, d)
    v6 = np.zeros(6)
    for b in (1, 7, 20, 29):
        mujoco.mj_objectVelocity(
            m, d, mujoco.mjtObj.mjOBJ_XBODY, b, v6, 0
        )  # [angular, linear], world axes, at the body frame origin
        np.testing.assert_allclose(ang[t, b - 1], v6[:3], atol=0.02 * max(1.0, np.linalg.norm(v6[:3])))
        np.testing.assert_allclose(lin[t, b - 1], v6[3:], atol=0.02 * max(1.0, np.linalg.norm(v6[3:])))


def test_gmr_pkl_layout(g1, tmp_path):
    motion = _stored(_moving(g1, T=30), tmp_path)
    path = export_motion(motion, g1, "gmr-pkl", tmp_path / "m.pkl")
    raw = path.read_bytes()
    assert b"numpy._core" not in raw  # loadable by numpy 1.x too
    with open(path, "rb") as fh:
        data = pickle.load(fh)
    assert data["fps"] == 50 and isinstance(data["fps"], int)
    np.testing.assert_allclose(data["root_rot"], rot.wxyz_to_xyzw(motion.root_quat_wxyz), atol=1e-12)  # xyzw
    assert data["root_pos"].shape == (30, 3) and data["dof_pos"].shape == (30, 23)
    assert data["link_body_list"] == list(g1.body_names)
    assert data["local_body_pos"].shape == (30, len(g1.body_names), 3)
    np.testing.assert_allclose(data["local_body_pos"][:, 0], 0.0, atol=1e-7)  # root frame: pelvis at the origin
    data["root_pos"][0, 0] = 1.0  # arrays are writable, as GMR's own


def _peer_npz(path, profile, names, T=20, **overrides):
    m = _moving(profile, T)
    fields = {
        "fps": np.array([30]),
        "joint_pos": m.dof_pos_rad.astype(np.float32),
        "joint_vel": m.dof_vel_rad_s.astype(np.float32),
        "body_pos_w": np.repeat(m.root_pos_m[:, None], 3, axis=1).astype(np.float32),
        "body_quat_w": np.repeat(m.root_quat_wxyz[:, None], 3, axis=1).astype(np.float32),
        "body_lin_vel_w": np.zeros((T, 3, 3), np.float32),
        "body_ang_vel_w": np.zeros((T, 3, 3), np.float32),
    }
    if names is not None:
        fields["joint_names"] = np.array(names)
    fields.update(overrides)
    np.savez(path, **fields)
    return m


def test_import_peer_npz_29_joints_with_suffix_into_23(g1, g1_29, tmp_path):
    names = [n + "_joint" for n in g1_29.joint_names]
    src = _peer_npz(tmp_path / "peer.npz", g1_29, names)
    with pytest.warns(InteropWarning, match="dropped") as rec:
        m = import_motion(tmp_path / "peer.npz", "mjlab-npz", g1)
    assert m.fps == 30.0 and m.joint_names == list(g1.joint_names) and m.clip_id == "peer"
    for k, n in enumerate(g1.joint_names):
        np.testing.assert_allclose(m.dof_pos_rad[:, k], src.dof_pos_rad[:, g1_29.joint_names.index(n)], atol=1e-6)
    assert "left_wrist_roll" in m.metadata["import"]["dropped_joints"]
    assert any("wrist" in str(r.message) for r in rec)


def test_import_gmr_pkl_without_names_and_with_numpy2_pickle(g1, g1_29, tmp_path):
    m29 = _moving(g1_29, 25)
    data = {
        "fps": 30,
        "root_pos": m29.root_pos_m,
        "root_rot": rot.wxyz_to_xyzw(m29.root_quat_wxyz),
        "dof_pos": m29.dof_pos_rad,
        "local_body_pos": None,
        "link_body_list": None,
    }
    with open(tmp_path / "gmr.pkl", "wb") as fh:
        pickle.dump(data, fh)  # numpy 2's own pickling, as GMR users on numpy 2 write it
    with pytest.warns(InteropWarning, match="MuJoCo order"):
        back = import_motion(tmp_path / "gmr.pkl", "gmr-pkl", g1_29)
    np.testing.assert_allclose(back.dof_pos_rad, m29.dof_pos_rad, atol=1e-12)
    np.testing.assert_allclose(back.root_quat_wxyz, m29.root_quat_wxyz, atol=1e-12)  # xyzw converted
    # into the 23-joint profile: wrists dropped
    with pytest.warns(InteropWarning):
        back23 = import_motion(tmp_path / "gmr.pkl", "gmr-pkl", g1)
    assert back23.dof_pos_rad.shape == (25, 23)


def test_pickle_that_runs_code_is_refused(g1, tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    with open(tmp_path / "evil.pkl", "wb") as fh:
        pickle.dump({"fps": 30, "root_pos": Evil()}, fh)
    with pytest.raises(InputError, match="refusing to load builtins.print"):
        import_motion(tmp_path / "evil.pkl", "gmr-pkl", g1)


def test_headerless_csv_needs_fps_and_reads_xyzw(g1_29, tmp_path):
    m = _moving(g1_29, 12)
    rows = np.concatenate([m.root_pos_m, rot.wxyz_to_xyzw(m.root_quat_wxyz), m.dof_pos_rad], axis=1)
    np.savetxt(tmp_path / "lafan.csv", rows, delimiter=",")
    with pytest.raises(InputError, match="--fps"):
        import_motion(tmp_path / "lafan.csv", "csv", g1_29)
    with pytest.warns(InteropWarning):
        back = import_motion(tmp_path / "lafan.csv", "csv", g1_29, fps=30.0)
    np.testing.assert_allclose(back.root_quat_wxyz, m.root_quat_wxyz, atol=1e-9)
    np.testing.assert_allclose(back.dof_pos_rad, m.dof_pos_rad, atol=1e-9)


def _gmr(path, profile, T=10, names=True, **over):
    m = _moving(profile, T)
    data = {
        "fps": 30,
        "root_pos": m.root_pos_m.copy(),
        "root_rot": rot.wxyz_to_xyzw(m.root_quat_wxyz),
        "dof_pos": m.dof_pos_rad.copy(),
    }
    if names:
        data["dof_names"] = list(profile.joint_names)
    data.update(over)
    with open(path, "wb") as fh:
        pickle.dump(data, fh)


def _nan_at(a, idx):
    a = np.array(a, dtype=np.float64)
    a[idx] = np.nan
    return a


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda p, g: _gmr(p, g, dof_pos=_nan_at(_moving(g, 10).dof_pos_rad, (4, 2))), r"'dof_pos' has 1 NaN.*frame 4"),
        (lambda p, g: _gmr(p, g, root_rot=np.zeros((10, 4))), r"'root_rot' has 10 quaternion\(s\) of zero norm"),
        (lambda p, g: _gmr(p, g, dof_names=list(g.joint_names)[:-1]), "joint count mismatch"),
        (
            lambda p, g: _gmr(p, g, dof_names=["left_hip_pitch_joint", "tail_joint"] + list(g.joint_names)[2:]),
            r"unknown to g1_23dof: \['tail_joint'\]",
        ),
        (lambda p, g: _gmr(p, g, names=False, dof_pos=np.zeros((10, 12))), "12 joint columns and no joint names"),
        (lambda p, g: _gmr(p, g, root_pos=np.zeros((9, 3))), "disagree on the number of frames"),
        (lambda p, g: _gmr(p, g, fps=0), "fps"),
        (lambda p, g: p.write_bytes(b"not a pickle"), "not a readable pickle|not a GMR"),
    ],
)
def test_bad_gmr_input_names_file_and_field(g1, tmp_path, make, needle):
    path = tmp_path / "bad.pkl"
    make(path, g1)
    with pytest.raises(InputError, match=needle) as exc:
        import_motion(path, "gmr-pkl", g1)
    assert str(path) in str(exc.value)


def test_bad_npz_and_csv_input(g1, tmp_path):
    _peer_npz(tmp_path / "z.npz", g1, list(g1.joint_names), body_quat_w=np.zeros((20, 3, 4), np.float32))
    with pytest.raises(
        InputError, match=r"z.npz: field 'body_quat_w' has 60 quaternion\(s\) of zero norm, first at frame 0, body 0"
    ):
        import_motion(tmp_path / "z.npz", "mjlab-npz", g1)
    _peer_npz(tmp_path / "n.npz", g1, list(g1.joint_names), body_pos_w=np.full((20, 3, 3), np.nan, np.float32))
    with pytest.raises(InputError, match="'body_pos_w' has 180 NaN"):
        import_motion(tmp_path / "n.npz", "mjlab-npz", g1)
    _peer_npz(tmp_path / "c.npz", g1, list(g1.joint_names)[:5])
    with pytest.raises(InputError, match="joint count mismatch"):
        import_motion(tmp_path / "c.npz", "mjlab-npz", g1)
    m = _stored(_moving(g1, 10), tmp_path)
    p = export_motion(m, g1, "csv", tmp_path / "x.csv")
    lines = p.read_text().splitlines()
    cells = lines[3].split(",")
    cells[12] = "nan"
    p.write_text("\n".join(lines[:3] + [",".join(cells)] + lines[4:]) + "\n")
    col = lines[0].split(",")[12]
    with pytest.raises(InputError, match=f"field '{col}' has 1 NaN.*frame 2"):
        import_motion(p, "csv", g1)


def test_export_refuses_bad_motion_and_writes_nothing(g1, tmp_path):
    m = _moving(g1, 10)
    m.dof_pos_rad[3, 3] = np.nan
    with pytest.raises(InputError, match=r"x.npz: clip 'walk': dof_pos_rad has non-finite values; nothing exported"):
        export_motion(m, g1, "mjlab-npz", tmp_path / "x.npz")
    m = _moving(g1, 10)
    m.dof_vel_rad_s[2, 0] = np.inf
    with pytest.raises(InputError, match="dof_vel_rad_s has non-finite values; nothing exported"):
        export_motion(m, g1, "csv", tmp_path / "v.csv")
    empty = m.replace(
        root_pos_m=np.zeros((0, 3)), root_quat_wxyz=np.zeros((0, 4)), dof_pos_rad=np.zeros((0, 23)), dof_vel_rad_s=None
    )
    for fmt in FORMATS:  # a file with no frames would be refused on import: none is written
        with pytest.raises(InputError, match="clip 'walk' has no frames; at least 1 needed; nothing exported"):
            export_motion(empty, g1, fmt, tmp_path / f"e{EXTENSIONS[fmt]}")
    assert not list(tmp_path.iterdir())


def test_interop_warnings_are_weightless_warnings_shown_on_one_line(g1, g1_29, tmp_path):
    names = [n + "_joint" for n in g1_29.joint_names]
    _peer_npz(tmp_path / "peer.npz", g1_29, names)
    with pytest.warns(WeightlessWarning, match="dropped") as rec:
        import_motion(tmp_path / "peer.npz", "mjlab-npz", g1)
    w = next(r for r in rec if "dropped" in str(r.message))
    assert w.category is InteropWarning
    assert w.filename.endswith(("interop/__init__.py", "interop\\__init__.py"))  # import_motion, not wmlabel.log
    shown = warnings.formatwarning(w.message, w.category, w.filename, w.lineno)
    assert shown == f"warning: {w.message}\n"


# ------------------------------------------------------------------------------- CLI


def _cli(*args):
    from wmlabel.cli import app

    return CliRunner().invoke(app, [*map(str, args)])


@pytest.mark.parametrize("fmt", FORMATS)
def test_cli_export_import_round_trip(g1, tmp_path, fmt):
    ds = tmp_path / "ds"
    originals = {c: _stored(_moving(g1, 30, c), tmp_path / c) for c in ("a", "b")}
    for m in originals.values():
        save_robot_motion(m, wds.clip_path(ds, m.clip_id))
    res = _cli("export", ds, "--format", fmt, "--out", tmp_path / "peer")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "peer").iterdir()) == [f"a{EXTENSIONS[fmt]}", f"b{EXTENSIONS[fmt]}"]
    res = _cli("import", tmp_path / "peer", "--format", fmt, "--robot", "g1_23dof", "--out", tmp_path / "back")
    assert res.exit_code == 0, res.output
    for c, m in originals.items():
        _assert_same(m, load_robot_motion(tmp_path / "back" / f"{c}.parquet"))


def test_cli_export_to_29_joints_and_single_file(g1, g1_29, tmp_path):
    m = _stored(_moving(g1, 20, "one"), tmp_path)
    f = save_robot_motion(m, tmp_path / "one.parquet")
    res = _cli("export", f, "--format", "mjlab-npz", "--out", tmp_path / "out.npz", "--robot", "g1_29dof")
    assert res.exit_code == 0, res.output
    data = np.load(tmp_path / "out.npz")
    assert data["joint_pos"].shape == (20, 29)
    names = list(data["joint_names"])
    assert np.all(data["joint_pos"][:, names.index("left_wrist_yaw_joint")] == 0)
    np.testing.assert_allclose(
        data["joint_pos"][:, names.index("left_knee_joint")],
        m.dof_pos_rad[:, g1.joint_names.index("left_knee")],
        atol=1e-6,
    )
    res = _cli("export", f, "--format", "csv", "--out", tmp_path / "out.npz")
    assert res.exit_code == 1 and "writes '.csv'" in res.output


def test_cli_import_bad_file_reported_and_skipped(g1, tmp_path):
    src = tmp_path / "peer"
    src.mkdir()
    _gmr(src / "good.pkl", g1)
    _gmr(src / "bad.pkl", g1, root_rot=np.zeros((10, 4)))
    res = _cli("import", src, "--format", "gmr-pkl", "--out", tmp_path / "out")
    assert res.exit_code == 1
    assert "bad.pkl: field 'root_rot'" in res.output
    assert sorted(p.name for p in (tmp_path / "out").glob("*.parquet")) == ["good.parquet"]


def test_cli_import_joint_names_option(g1, tmp_path):
    names = list(g1.joint_names)
    _gmr(tmp_path / "noname.pkl", g1, names=False, dof_pos=_moving(g1, 10).dof_pos_rad[:, ::-1].copy())
    res = _cli(
        "import",
        tmp_path / "noname.pkl",
        "--format",
        "gmr-pkl",
        "--out",
        tmp_path / "o",
        "--joint-names",
        ",".join(reversed(names)),
    )
    assert res.exit_code == 0, res.output
    back = load_robot_motion(tmp_path / "o" / "noname.parquet")
    np.testing.assert_allclose(back.dof_pos_rad, _moving(g1, 10).dof_pos_rad, atol=1e-6)


# ---------------------------------------------------------------------------- holosoma (qpos / qvel layout)

# What holosoma's G1 config (holosoma/config_values/robot.py, g1 29-DOF) makes its MotionLoader look up by exact
# name in a motion file; the two foot contact points are aliased to the ankle roll links (FAKE_BODY_NAME_ALIASES).
HOLOSOMA_G1_BODIES = [
    "pelvis",
    "left_hip_pitch_link",
    "left_hip_roll_link",
    "left_hip_yaw_link",
    "left_knee_link",
    "left_ankle_pitch_link",
    "left_ankle_roll_link",
    "left_ankle_roll_link",
    "right_hip_pitch_link",
    "right_hip_roll_link",
    "right_hip_yaw_link",
    "right_knee_link",
    "right_ankle_pitch_link",
    "right_ankle_roll_link",
    "right_ankle_roll_link",
    "waist_yaw_link",
    "waist_roll_link",
    "torso_link",
    "left_shoulder_pitch_link",
    "left_shoulder_roll_link",
    "left_shoulder_yaw_link",
    "left_elbow_link",
    "left_wrist_roll_link",
    "left_wrist_pitch_link",
    "left_wrist_yaw_link",
    "right_shoulder_pitch_link",
    "right_shoulder_roll_link",
    "right_shoulder_yaw_link",
    "right_elbow_link",
    "right_wrist_roll_link",
    "right_wrist_pitch_link",
    "right_wrist_yaw_link",
]


def _holosoma_loader_checks(path, dof_names):
    """What holosoma's MotionLoader._load_data_from_motion_npz and _get_index_of_a_in_b do with a file."""
    with np.load(path) as data:  # plain np.load, as holosoma: no allow_pickle
        dt = 1.0 / float(data["fps"][0])
        names, bodies = data["joint_names"].tolist(), data["body_names"].tolist()
        joint_pos, joint_vel = data["joint_pos"][:, 7:], data["joint_vel"][:, 6:]
        assert len(names) == joint_pos.shape[1] == joint_vel.shape[1]
        assert len(bodies) == data["body_pos_w"].shape[1] == data["body_quat_w"].shape[1]
        for k in ("body_lin_vel_w", "body_ang_vel_w"):
            assert data[k].shape == data["body_pos_w"].shape
        assert all(n in names for n in dof_names) and all(b in bodies for b in HOLOSOMA_G1_BODIES)
        return dt, {k: data[k] for k in data.files}


@pytest.mark.parametrize("profile_name", ["g1_23dof", "g1_29dof"])
def test_holosoma_npz_passes_holosoma_loader_checks(profile_name, tmp_path, request):
    profile = request.getfixturevalue("g1" if profile_name == "g1_23dof" else "g1_29")
    g1_29 = request.getfixturevalue("g1_29")
    motion = _stored(_moving(profile, T=40), tmp_path)
    path = export_motion(motion, profile, "holosoma-npz", tmp_path / "m.npz")
    dof_names = [n + "_joint" for n in g1_29.joint_names]  # holosoma's G1 dof_names
    dt, data = _holosoma_loader_checks(path, dof_names)
    assert dt == pytest.approx(1 / FPS)
    assert data["joint_pos"].shape == (40, 36) and data["joint_vel"].shape == (40, 35)
    assert data["joint_names"].tolist() == dof_names  # MuJoCo order, with the suffix
    # root in front: the pelvis pose, as body_pos_w / body_quat_w hold it
    pelvis = data["body_names"].tolist().index("pelvis")
    np.testing.assert_allclose(data["joint_pos"][:, :3], data["body_pos_w"][:, pelvis], atol=1e-6)
    np.testing.assert_allclose(data["joint_pos"][:, 3:7], data["body_quat_w"][:, pelvis], atol=1e-6)
    # qvel as MuJoCo defines it (free joint: world linear, body-frame angular), from central differences of qpos
    m = g1_29.model
    qpos = data["joint_pos"].astype(np.float64)
    for t in (1, 20, 38):
        qvel = np.zeros(m.nv)
        mujoco.mj_differentiatePos(m, qvel, 2 * dt, qpos[t - 1], qpos[t + 1])
        np.testing.assert_allclose(data["joint_vel"][t], qvel, atol=2e-3 * max(1.0, np.abs(qvel).max()))
    if profile_name == "g1_23dof":  # the wrists the profile locks: at their locked angle, still
        wrists = [k for k, n in enumerate(dof_names) if "wrist" in n]
        assert (
            len(wrists) == 6
            and not data["joint_pos"][:, 7:][:, wrists].any()
            and not data["joint_vel"][:, 6:][:, wrists].any()
        )


def _holosoma_like(path, g1_29, T=30, names=True, **over):
    """A file in holosoma's own layout (as its retargeter writes: a 'world' body first, float64, int fps)."""
    m = _moving(g1_29, T)
    qpos = np.concatenate([m.root_pos_m, m.root_quat_wxyz, m.dof_pos_rad], axis=1)
    lin = np.gradient(m.root_pos_m, 1 / FPS, axis=0)
    ang = rot.quat_rotate(rot.quat_conj(m.root_quat_wxyz), angular_velocity_world(m.root_quat_wxyz, FPS))
    qvel = np.concatenate([lin, ang, m.dof_vel_rad_s], axis=1)
    B = len(g1_29.body_names) + 1
    body_pos = np.zeros((T, B, 3))
    body_pos[:, 1] = m.root_pos_m
    body_quat = np.tile([1.0, 0, 0, 0], (T, B, 1))
    body_quat[:, 1] = m.root_quat_wxyz
    fields = {
        "fps": np.array([50]),
        "joint_pos": qpos,
        "joint_vel": qvel,
        "body_pos_w": body_pos,
        "body_quat_w": body_quat,
        "body_lin_vel_w": np.zeros((T, B, 3)),
        "body_ang_vel_w": np.zeros((T, B, 3)),
        "body_names": np.array(["world", *g1_29.body_names]),
    }
    if names:
        fields["joint_names"] = np.array([n + "_joint" for n in g1_29.joint_names])
    fields.update(over)
    np.savez(path, **fields)
    return m


def test_import_holosoma_layout_by_widths_and_names(g1, g1_29, tmp_path):
    src = _holosoma_like(tmp_path / "holo.npz", g1_29)
    with warnings.catch_warnings():
        warnings.simplefilter("error", InteropWarning)
        m = import_motion(tmp_path / "holo.npz", "mjlab-npz", g1_29)
    assert m.fps == 50.0 and m.dof_pos_rad.shape == (30, 29)
    np.testing.assert_allclose(m.root_pos_m, src.root_pos_m, atol=1e-12)  # from qpos[:, :3], not the 'world' body
    np.testing.assert_allclose(m.root_quat_wxyz, src.root_quat_wxyz, atol=1e-12)
    np.testing.assert_allclose(m.dof_pos_rad, src.dof_pos_rad, atol=1e-12)
    np.testing.assert_allclose(m.dof_vel_rad_s, src.dof_vel_rad_s, atol=1e-12)  # qvel[:, 6:]
    # into the 23-joint profile: moving wrists dropped with a warning
    with pytest.warns(InteropWarning, match="dropped"):
        m23 = import_motion(tmp_path / "holo.npz", "holosoma-npz", g1)
    np.testing.assert_allclose(
        m23.dof_pos_rad[:, g1.joint_names.index("left_knee")], src.dof_pos_rad[:, g1_29.joint_names.index("left_knee")]
    )
    # without joint names the widths decide: 36 / 35 = 29 joints in MuJoCo order
    _holosoma_like(tmp_path / "nonames.npz", g1_29, names=False)
    with pytest.warns(InteropWarning, match="no joint names"):
        m = import_motion(tmp_path / "nonames.npz", "mjlab-npz", g1_29)
    np.testing.assert_allclose(m.dof_pos_rad, src.dof_pos_rad, atol=1e-12)


def test_export_holosoma_then_import_either_npz_format(g1_29, tmp_path):
    motion = _stored(_moving(g1_29, T=25), tmp_path)
    path = export_motion(motion, g1_29, "holosoma-npz", tmp_path / "h.npz")
    for fmt in ("mjlab-npz", "holosoma-npz"):
        _assert_same(motion, import_motion(path, fmt, g1_29))


def test_npz_widths_fitting_no_layout_get_one_line(g1_29, tmp_path):
    _holosoma_like(tmp_path / "odd.npz", g1_29, joint_vel=np.zeros((30, 36)))
    res = _cli("import", tmp_path / "odd.npz", "--format", "mjlab-npz", "--robot", "g1_29dof", "--out", tmp_path / "o")
    assert res.exit_code == 1 and not (tmp_path / "o").exists()
    line = next(ln for ln in res.output.splitlines() if ln.startswith("error: "))
    assert line == (
        f"error: {tmp_path / 'odd.npz'}: joint count mismatch: joint_pos has 36 columns (joint_vel 36) for 29 "
        "joint_names; expected joint_pos 29 with joint_vel 29 (joints only, as mjlab writes) or 36 with joint_vel 35 "
        "(MuJoCo qpos / qvel: root xyz + quaternion wxyz / 6 root velocities, then the joints, as holosoma writes)"
    )


def test_every_export_writes_the_mjcf_joint_names_and_imports_read_both(g1, tmp_path):
    """mjlab / holosoma npz ``joint_names``, GMR pkl ``dof_names`` and the CSV header carry the robot MJCF's names
    (``left_hip_pitch_joint``); a file naming the joints either way imports to the same motion."""
    m = _stored(_moving(g1, 20, "names"), tmp_path)
    mjcf = [n + "_joint" for n in g1.joint_names]
    for fmt, ext in (("mjlab-npz", "npz"), ("holosoma-npz", "npz"), ("gmr-pkl", "pkl"), ("csv", "csv")):
        path = export_motion(m, g1, fmt, tmp_path / f"{fmt}.{ext}")
        if fmt == "csv":
            header = path.read_text().splitlines()[0].split(",")
            written = [h.removesuffix("_rad") for h in header[9:]]
        elif fmt == "gmr-pkl":
            with open(path, "rb") as fh:
                written = list(pickle.load(fh)["dof_names"])
        else:
            written = list(np.load(path)["joint_names"])
        # holosoma carries every joint of the MJCF (the locked ones too), the others the profile's
        assert written == ([n + "_joint" for n in mjcf_joint_order(g1)] if fmt == "holosoma-npz" else mjcf), fmt
        # the same file with the short names imports to the same joint values
        if fmt == "csv":
            short = path.read_text().replace("_joint_rad", "_rad")
            (tmp_path / "short.csv").write_text(short)
            a, b = import_motion(path, fmt, g1), import_motion(tmp_path / "short.csv", fmt, g1)
        elif fmt == "gmr-pkl":
            with open(path, "rb") as fh:
                data = pickle.load(fh)
            data["dof_names"] = [n.removesuffix("_joint") for n in data["dof_names"]]
            with open(tmp_path / "short.pkl", "wb") as fh:
                pickle.dump(data, fh)
            a, b = import_motion(path, fmt, g1), import_motion(tmp_path / "short.pkl", fmt, g1)
        else:
            data = dict(np.load(path))
            data["joint_names"] = np.array([n.removesuffix("_joint") for n in data["joint_names"]])
            np.savez(tmp_path / "short.npz", **data)
            a, b = import_motion(path, fmt, g1), import_motion(tmp_path / "short.npz", fmt, g1)
        assert a.joint_names == list(g1.joint_names) == b.joint_names, fmt
        np.testing.assert_allclose(a.dof_pos_rad, b.dof_pos_rad, atol=0, err_msg=fmt)
        np.testing.assert_allclose(a.dof_pos_rad, m.dof_pos_rad, atol=1e-6, err_msg=fmt)
