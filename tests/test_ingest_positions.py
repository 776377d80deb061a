"""The global-joint-positions reader: each layout preset on small files built here, the shared samples'
positions retargeted against their full-rotation retarget, and the one-line errors through the CLI."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_untrusted_input import _assert_one_line_error, _cli

from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.ingest import read_source
from wmlabel.ingest.layouts import LAYOUTS
from wmlabel.ingest.positions import PositionOptions, layout_positions, read_positions
from wmlabel.ingest.skeleton import human_motion_from_smpl, neutral_skeleton
from wmlabel.log import WeightlessWarning

REQUIRED = ("pelvis", "left_hip", "right_knee", "left_ankle", "right_shoulder", "left_elbow", "right_wrist")


def _walk(T=40, fps=30.0, height_m=1.70):
    """A short synthetic SMPL walk (neutral skeleton, Z-up, on the floor) with arms swinging."""
    t = np.arange(T) / fps
    bp = np.zeros((T, 21, 3))
    bp[:, 0, 0] = 0.4 * np.sin(2 * np.pi * t)
    bp[:, 1, 0] = -0.4 * np.sin(2 * np.pi * t)
    bp[:, 3, 0] = 0.4 * np.clip(np.sin(2 * np.pi * t), 0, None)
    bp[:, 4, 0] = 0.4 * np.clip(-np.sin(2 * np.pi * t), 0, None)
    bp[:, 15, 2] = -1.0
    bp[:, 16, 2] = 1.0
    bp[:, 17, 1] = -0.5 * (1 + np.sin(2 * np.pi * t))  # the left elbow bends
    go = np.tile([np.pi / 2, 0.0, 0.0], (T, 1))  # SMPL y-up body stood up in the Z-up world, facing -y
    tr = np.stack([0 * t, -0.8 * t, 0 * t + 0.92], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WeightlessWarning)
        return human_motion_from_smpl(go, bp, tr, fps, "walk", neutral_skeleton(height_m))


@pytest.fixture(scope="module")
def walk():
    return _walk()


def _pos(human, name):
    return human.joint_pos_m[:, human.joint_names.index(name)]


def test_presets_are_holosoma_and_issue_tables():
    """Counts and landmarks of holosoma-retargeting's four layouts, and the 15-body order as specified."""
    assert {k: v.num_joints for k, v in LAYOUTS.items()} == dict(
        smplh=52, smplx=22, lafan=22, mocap=53, amp15=15, smpl22=22
    )
    h = LAYOUTS["smplh"].joints
    assert h[:5] == ("Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Toe") and h[9:14] == ("Torso", "Spine", "Chest",
                                                                                      "Neck", "Head")  # fmt: skip
    assert h[14:18] == ("L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist") and h[33] == "R_Thorax" and h[-1] == "R_Thumb3"
    assert LAYOUTS["lafan"].joints[:5] == ("Hips", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")
    m = LAYOUTS["mocap"].joints
    assert m[:9] == ("Hips", "Spine", "Spine1", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand")
    assert m[9] == "LeftHandThumb1" and m[24] == "RightShoulder" and m[-2:] == ("LeftFootMod", "RightFootMod")
    assert LAYOUTS["smplx"].joints[9:12] == ("Spine3", "L_Foot", "R_Foot")
    assert LAYOUTS["amp15"].joints == (
        "pelvis", "torso", "head", "right_upper_arm", "right_lower_arm", "right_hand", "left_upper_arm",
        "left_lower_arm", "left_hand", "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin",
        "left_foot",
    )  # fmt: skip
    assert LAYOUTS["smpl22"].up_axis == "y" and all(v.up_axis == "z" for k, v in LAYOUTS.items() if k != "smpl22")


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_each_preset_reads_back_the_joints_it_maps(tmp_path, walk, layout):
    """A file of each preset (no names, --layout) gives the mapped SMPL joints where they were, Z-up, on the
    floor, the stature from the legs, and identity-like orientations only where the pose is the rest pose."""
    P = layout_positions(walk, layout).astype(np.float32)
    path = tmp_path / "clip.npz"
    np.savez(path, global_joint_positions=P, fps=np.float64(30.0))
    (h,) = read_source(path, positions=PositionOptions(layout=layout))
    assert h.fps == 30.0 and h.num_frames == walk.num_frames
    assert h.metadata["ingest"]["layout"] == layout and h.metadata["source"]["format"] == f"positions_{layout}"
    lay = LAYOUTS[layout]
    for file_joint, smpl in lay.smpl.items():
        np.testing.assert_allclose(_pos(h, smpl), _pos(walk, smpl), atol=2e-3, err_msg=f"{layout} {file_joint}")
    assert set(REQUIRED) <= set(h.joint_names)
    assert h.subject_height_m == pytest.approx(1.70, abs=0.01)
    assert np.isfinite(h.joint_quat_wxyz).all()
    assert np.allclose(np.linalg.norm(h.joint_quat_wxyz, axis=-1), 1.0)
    parents = h.joint_parents
    assert parents[h.joint_names.index("pelvis")] == -1
    assert h.joint_names[parents[h.joint_names.index("left_elbow")]] == "left_shoulder"


def test_names_in_any_order_and_spelling_are_mapped_by_name(tmp_path, walk):
    """joint_names decide the columns: a shuffled lafan file with its names needs no --layout; SMPL names
    spelt L_/R_ or left_/right_ are the same joint."""
    lay = LAYOUTS["lafan"]
    expected = {"LeftForeArm": "left_elbow", "RightToeBase": "right_foot", "Hips": "pelvis", "Spine2": "spine3",
                "LeftShoulder": "left_collar", "RightArm": "right_shoulder", "LeftFoot": "left_ankle"}  # fmt: skip
    P = layout_positions(walk, "lafan")
    order = np.random.default_rng(0).permutation(lay.num_joints)
    path = tmp_path / "named.npz"
    np.savez(path, global_joint_positions=P[:, order], joint_names=np.array(lay.joints)[order], fps=30)
    (h,) = read_source(path)
    assert h.metadata["ingest"]["layout"] == "lafan"
    for fj, smpl in expected.items():
        np.testing.assert_allclose(_pos(h, smpl), P[:, lay.joints.index(fj)], atol=1e-9)
    smpl_names = [n.replace("left_", "L_").replace("right_", "R_").title() for n in LAYOUTS["smpl22"].joints]
    np.savez(path, global_joint_positions=layout_positions(walk, "smplx"), joint_names=np.array(smpl_names), fps=30)
    assert read_source(path)[0].metadata["ingest"]["layout"] == "smplx"
    assert read_source(path, positions=PositionOptions(layout="smpl22"))[0].metadata["ingest"]["up_axis"] == "y"


def test_up_axis_units_fps_and_height_from_file_options_or_layout(tmp_path, walk):
    """A Y-up .npy (HumanML3D) comes out Z-up; centimetres and millimetres are turned to metres; the file's
    values win over the options (with a warning), options over the layout's defaults; height: --height-m,
    then the file's, then the legs."""
    npy = tmp_path / "h3d.npy"
    np.save(npy, layout_positions(walk, "smpl22"))  # Y-up
    (h,) = read_source(npy, positions=PositionOptions(layout="smpl22", fps=20))
    assert h.fps == 20.0 and h.metadata["ingest"]["up_axis"] == "y"
    np.testing.assert_allclose(h.joint_pos_m, walk.joint_pos_m[:, :22], atol=1e-6)
    assert _pos(h, "pelvis")[:, 2].mean() > 0.8  # standing: Z is up
    cm = tmp_path / "cm.npz"
    np.savez(cm, global_joint_positions=layout_positions(walk, "smplx") * 100, units="cm", fps=30, height=1.9)
    with pytest.warns(WeightlessWarning, match="units"):
        (h,) = read_source(cm, positions=PositionOptions(layout="smplx", units="mm"))
    np.testing.assert_allclose(h.joint_pos_m[..., :2], walk.joint_pos_m[:, :22, :2], atol=1e-5)
    dz = h.joint_pos_m[..., 2] - walk.joint_pos_m[:, :22, 2]  # a taller subject's soles sit lower: one shift
    assert np.ptp(dz) < 1e-5 and 0 < dz.mean() < 0.02
    assert h.subject_height_m == 1.9 and h.metadata["ingest"]["height_from"] == "file"
    assert read_source(cm, height_m=1.6, positions=PositionOptions(layout="smplx"))[0].subject_height_m == 1.6
    mm = tmp_path / "mm.npz"
    np.savez(mm, global_joint_positions=layout_positions(walk, "smplx") * 1000, fps=30)
    (h,) = read_source(mm, positions=PositionOptions(layout="smplx", units="mm", up_axis="z"))
    np.testing.assert_allclose(h.joint_pos_m, walk.joint_pos_m[:, :22], atol=1e-5)
    tall = _walk(height_m=1.85)
    np.savez(mm, global_joint_positions=layout_positions(tall, "amp15"), fps=30)
    assert read_source(mm, positions=PositionOptions(layout="amp15"))[0].subject_height_m == pytest.approx(1.85, 0.01)


def test_orientations_from_limb_directions():
    """The rest pose facing +x has identity orientations; turned 90° about z, every joint turns with it;
    a bent elbow turns the forearm about the bend axis, not the upper arm."""
    from wmlabel.ingest.limb_frames import orientations_from_positions, rest_positions_canonical
    from wmlabel.ingest.positions import smpl_subset

    names, parents = smpl_subset(LAYOUTS["smpl22"].smpl.values())
    rest = rest_positions_canonical(names)
    q = orientations_from_positions(rest[None], names, parents)
    np.testing.assert_allclose(np.abs(q[..., 0]), 1.0, atol=1e-9)
    yaw = rot.matrix_about("z", np.array([np.pi / 2]))[0]
    q = orientations_from_positions((rest @ yaw.T)[None], names, parents)
    expect = rot.quat_about("z", np.pi / 2)
    np.testing.assert_allclose(np.abs(np.sum(q[0] * expect, axis=-1)), 1.0, atol=1e-9)
    bent = rest.copy()
    e, w = names.index("left_elbow"), names.index("left_wrist")
    fore = rest[w] - rest[e]
    bend = rot.matrix_about("z", np.array([np.pi / 2]))[0]  # forearm swung forward about the vertical
    bent[w] = rest[e] + bend @ fore
    q = orientations_from_positions(bent[None], names, parents)[0]
    assert abs(q[names.index("left_shoulder"), 0]) == pytest.approx(1.0)
    new = bend @ fore
    np.testing.assert_allclose(rot.quat_rotate(q[e], fore), new, atol=1e-9)  # the rest forearm onto the bent one
    angle = np.arccos(np.dot(fore, new) / np.dot(fore, fore))
    assert np.linalg.norm(rot.quat_to_rotvec(q[e])) == pytest.approx(angle)  # the smallest such turn


def test_a_clip_without_toes_retargets_without_flips(tmp_path, g1, walk):
    """The 15-body layout has no toe: the foot frame follows the shin, and the retarget stays smooth."""
    from wmlabel.retarget import retarget

    path = tmp_path / "amp.npz"
    np.savez(path, global_joint_positions=layout_positions(walk, "amp15"), fps=30)
    (h,) = read_source(path)
    assert "left_foot" not in h.joint_names
    _, rep = retarget(h, g1)
    assert rep["flips"] == 0 and rep["sole_under_floor_1cm_frac"] == 0.0


# ------------------------------------------------------------------ the shared samples, positions alone

#: GMR's jitter (rad/frame²) on each sample (docs/retarget.md)
GMR_JITTER = {"amass_dmpl_sample.npz": 0.0141, "cmu_131_01.bvh": 0.0048, "gvhmr_tennis_hmr4d_results.pt": 0.0153}
CASES = [
    ("amass_dmpl_sample.npz", "smpl22"),
    ("amass_dmpl_sample.npz", "amp15"),
    ("cmu_131_01.bvh", "lafan"),
    ("cmu_131_01.bvh", "amp15"),
    ("gvhmr_tennis_hmr4d_results.pt", "smplh"),
    ("gvhmr_tennis_hmr4d_results.pt", "amp15"),
]


@pytest.fixture(scope="module")
def full_retargets(g1):
    """Per sample: the clip as its reader gives it, its full-rotation retarget's report, and that clip's
    own scaled targets (the reference for the keypoint error of the positions-only retarget)."""
    from conftest import shared_file

    from wmlabel.retarget import default_config, retarget
    from wmlabel.retarget.quality import sole_points_local
    from wmlabel.retarget.targets import build_targets

    cache = {}

    def get(name):
        if name not in cache:
            full = read_source(shared_file(name))[0]
            _, rep = retarget(full, g1)
            cache[name] = (full, rep, build_targets(full, default_config(g1), sole_points_local(g1)))
        return cache[name]

    return get


@pytest.mark.parametrize("name,layout", CASES)
def test_positions_alone_meet_the_quality_bars(tmp_path, g1, full_retargets, name, layout):
    """The sample's joint positions in a layout, read back (no height, no names: --layout, --fps) and
    retargeted: keypoint error against the full clip's targets within 1.2x the full-rotation retarget's,
    jitter <= GMR's, no flips, no sole more than 1 cm under the floor."""
    from wmlabel.retarget import default_config, retarget
    from wmlabel.robots.kinematics import replay

    full, rep_full, tg = full_retargets(name)
    path = tmp_path / f"clip_{layout}.npy"
    np.save(path, layout_positions(full, layout).astype(np.float32))
    (h,) = read_source(path, positions=PositionOptions(layout=layout, fps=full.fps))
    motion, rep = retarget(h, g1)
    cfg = default_config(g1)
    tracked = np.array([b.w2[0] > 0 for b in cfg.bodies])
    q = np.concatenate([motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad], axis=1)
    body = replay(g1.model, q).body_pos([b.body for b in cfg.bodies])
    kp_vs_full = float(np.linalg.norm(body - tg.pos, axis=-1)[:, tracked].mean())
    assert kp_vs_full <= 1.2 * rep_full["keypoint_error_mean_m"]
    assert rep["jitter_rad_frame2"] <= GMR_JITTER[name]
    assert rep["flips"] == 0
    assert rep["sole_under_floor_1cm_frac"] == 0.0
    assert rep["joint_limit_violations"] == 0


# ------------------------------------------------------------------ one-line errors through the CLI




def _bad(tmp_path, name, **fields):
    path = tmp_path / name
    if name.endswith(".npy"):
        np.save(path, fields["global_joint_positions"])
    else:
        np.savez(path, **fields)
    return path


@pytest.mark.parametrize(
    "name,fields,args,needle",
    [
        ("a.npy", dict(global_joint_positions=np.zeros((5, 22, 3))), (), "give --layout"),
        ("b.npz", dict(global_joint_positions=np.zeros((5, 30, 3)), fps=30), (), "30 joints, which fits no layout"),
        ("c.npz", dict(global_joint_positions=np.zeros((5, 22, 3)), fps=30), (), "smplx, lafan, smpl22 all have 22"),
        ("d.npz", dict(global_joint_positions=np.zeros((5, 22, 3)), fps=30), ("--layout", "amp15"), "layout 'amp15'"),
        ("e.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), fps=30, joint_names=np.array(
            LAYOUTS["amp15"].joints[:-1] + ("left_toe",))), ("--layout", "amp15"), "not in layout 'amp15': left_toe"),
        ("f.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), joint_names=np.array(["a"] * 14 + ["b"])), (),
         "names a joint twice"),
        ("g.npz", dict(global_joint_positions=np.zeros((5, 15)), fps=30), (), "expected (T, J, 3)"),
        ("h.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), fps=30, joint_names=np.array(["pelvis"])), (),
         "1 name(s)"),
        ("i.npz", dict(global_joint_positions=np.full((5, 15, 3), np.nan), fps=30), (), "NaN/inf value(s)"),
        ("j.npz", dict(global_joint_positions=np.zeros((5, 15, 3))), (), "no frame rate"),
        ("k.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), fps=30, up_axis="x"), (), "'up_axis' is 'x'"),
        ("l.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), fps=-1), (), "'fps' must be a positive"),
        ("m.npz", dict(global_joint_positions=np.zeros((5, 15, 3)), fps=30, joint_names=np.array(
            [n for n in LAYOUTS["amp15"].joints if n != "left_lower_arm"] + ["torso2"])), (), "fit no layout"),
        ("n.npz", dict(global_joint_positions=np.zeros((5, 3, 3)), fps=30, joint_names=np.array(
            ["pelvis", "left_thigh", "right_thigh"])), (), "lacks joints the retarget needs"),
    ],
)  # fmt: skip
def test_bad_files_give_one_line_errors(tmp_path, name, fields, args, needle):
    path = _bad(tmp_path, name, **fields)
    _assert_one_line_error(_cli("ingest", path, "--out", tmp_path / "out", *args), path, needle)


def test_units_not_metres_are_caught_and_options_checked(tmp_path, walk):
    path = tmp_path / "cm.npz"
    np.savez(path, global_joint_positions=layout_positions(walk, "amp15") * 100, fps=30)
    _assert_one_line_error(_cli("ingest", path, "--out", tmp_path / "out"), path, "give --units (cm fits)")
    res = _cli("ingest", path, "--out", tmp_path / "o2", "--units", "cm")
    assert res.exit_code == 0, res.output
    for opt, val in (("--layout", "smpl23"), ("--up-axis", "x"), ("--units", "inch"), ("--fps", "0")):
        res = _cli("ingest", path, "--out", tmp_path / "o3", opt, val)
        assert res.exit_code == 1 and f"error: {opt}" in res.output, res.output


def test_pickled_joint_names_and_npy_are_refused_unrun(tmp_path):
    """joint_names must be a plain text array; an object array (a pickle) is never loaded."""
    path = tmp_path / "obj.npz"
    np.savez(path, global_joint_positions=np.zeros((5, 15, 3)), fps=30,
             joint_names=np.array(list(LAYOUTS["amp15"].joints), dtype=object))  # fmt: skip
    _assert_one_line_error(_cli("ingest", path, "--out", tmp_path / "out"), path, "holds Python objects")
    npy = tmp_path / "obj.npy"
    np.save(npy, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    res = _cli("ingest", npy, "--out", tmp_path / "out", "--layout", "amp15")
    _assert_one_line_error(res, npy, "holds Python objects")
    with pytest.raises(InputError, match="give --layout"):
        read_positions(npy)


def test_retarget_and_pipeline_take_the_layout(tmp_path, walk):
    """`wmlabel retarget --layout --fps` reads a bare .npy at that rate; a pipeline's [inputs] layout does the same,
    and an unknown layout there is refused when the file is loaded."""
    from wmlabel.pipeline.config import load_pipeline
    from wmlabel.pipeline.inputs import prepare_tasks
    from wmlabel.pipeline.keys import retarget_key

    npy = tmp_path / "in" / "walk.npy"
    npy.parent.mkdir()
    np.save(npy, layout_positions(walk, "smpl22").astype(np.float32))
    res = _cli("retarget", npy, "--out", tmp_path / "rt", "--layout", "smpl22", "--fps", "30")
    assert res.exit_code == 0, res.output
    from wmlabel.motion import load_robot_motion

    m = load_robot_motion(tmp_path / "rt" / "walk.parquet")
    assert m.fps == 30 and m.num_frames == walk.num_frames
    assert m.metadata["retarget"]["ingest"]["layout"] == "smpl22"
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "run"}"\n[inputs]\npaths = ["{npy.parent}"]\nlayout = "smpl22"\n')
    cfg = load_pipeline(toml)
    (task,) = prepare_tasks(cfg)
    assert task.layout == "smpl22" and task.input_path.endswith("walk.npy")
    task.layout = None
    key_without = retarget_key(task)
    task.layout = "amp15"
    assert retarget_key(task) != key_without
    toml.write_text(f'[inputs]\npaths = ["{npy.parent}"]\nlayout = "smpl23"\n')
    with pytest.raises(InputError, match=r"\[inputs\] layout 'smpl23' is not a layout"):
        load_pipeline(toml)
