"""wmlabel view (rerun recordings) and wmlabel plot (PNG figures).

Inputs are built here: a scripted sit-down of the G1 (FK-consistent contacts, CoM and support polygon)
wrapped in Labels with a weightless interval and the chair preset as the scene.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import standing_motion
from typer.testing import CliRunner

T_FRAMES = 45
FPS = 30.0
INTERVAL = (25, 40)  # [start, stop) frames of the weightless interval


# ---------------------------------------------------------------------------- inputs


def sit_motion(profile, clip_id: str = "sit_demo"):
    """Default pose lowering onto a seat behind: hips and knees flex, root moves back and down."""
    from wmlabel.motion import RobotMotion

    T = T_FRAMES
    s = np.clip((np.arange(T) - 5) / 25.0, 0.0, 1.0)
    s = s * s * (3 - 2 * s)  # smoothstep
    dof = np.tile(profile.default_pose_rad, (T, 1))
    j = {n: i for i, n in enumerate(profile.joint_names)}
    for side in ("left", "right"):
        dof[:, j[f"{side}_hip_pitch"]] += -1.2 * s
        dof[:, j[f"{side}_knee"]] += 1.0 * s
        dof[:, j[f"{side}_ankle_pitch"]] += 0.1 * s
        dof[:, j[f"{side}_shoulder_pitch"]] += -0.5 * s
    dof[:, j["waist_pitch"]] += 0.2 * s
    root = np.zeros((T, 3))
    root[:, 0] = -0.22 * s
    root[:, 2] = profile.default_root_height_m - 0.30 * s
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    return RobotMotion(
        clip_id=clip_id,
        fps=FPS,
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=root,
        root_quat_wxyz=quat,
        dof_pos_rad=dof,
        metadata={"source": {"file": None, "format": "synthetic"}},
    )


def sit_labels(profile, motion=None):
    """Labels for :func:`sit_motion`: feet always on the ground, pelvis on the seat from the interval's
    start; inside the interval the legs and waist_yaw are active, waist roll/pitch and arms weightless."""
    from scipy.spatial import ConvexHull

    from wmlabel.motion import Labels
    from wmlabel.scene import preset

    motion = motion or sit_motion(profile)
    T, K = motion.num_frames, len(profile.joint_names)
    m = profile.model
    d = mujoco.MjData(m)
    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    soles = [m.geom(g).id for g in profile.sole_geoms]
    com, polys, pts, nrms, pbodies, cbodies, sbodies = [], [], [], [], [], [], []
    for t in range(T):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com.append(d.subtree_com[0].copy())
        sole_xy = d.geom_xpos[soles][:, :2]
        polys.append(sole_xy[ConvexHull(sole_xy).vertices])
        feet = list(profile.foot_bodies)
        p = [np.r_[d.xpos[m.body(b).id][:2], 0.0] for b in feet]
        bodies = list(feet)
        if t >= INTERVAL[0]:
            p.append(np.r_[d.xpos[m.body("pelvis").id][:2], 0.25])
            bodies.append("pelvis")
        pts.append(np.array(p))
        nrms.append(np.tile([0.0, 0.0, 1.0], (len(p), 1)))
        pbodies.append(bodies)
        cbodies.append(sorted(set(bodies)))
        sbodies.append(sorted(set(bodies)))
    wl = np.zeros(T, bool)
    wl[INTERVAL[0] : INTERVAL[1]] = True
    legs = [n for n in profile.joint_names if any(k in n for k in ("hip", "knee", "ankle"))]
    active = np.zeros((T, K), bool)
    for k, n in enumerate(profile.joint_names):
        active[:, k] = n in legs or n == profile.waist_joint
    target = np.where(wl[:, None], active.astype(float), 1.0)
    return Labels(
        motion=motion,
        contact_bodies=cbodies,
        contact_points_m=pts,
        contact_normals=nrms,
        contact_point_bodies=pbodies,
        supporting_bodies=sbodies,
        com_pos_m=np.array(com),
        support_polygon_xy_m=polys,
        com_in_support=~wl,
        weightless_interval=wl,
        joint_active=active,
        wm_target=target,
        metadata={"scene": preset("chair").to_dict(), "params": {"support_rule": "synthetic"}},
    )


def human_of(profile, motion, clip_id: str | None = None):
    """A 'human' whose joints are the robot's body origins (FK), parents the body tree: enough to check
    the skeleton drawing without SMPL."""
    from wmlabel.motion import HumanMotion

    m = profile.model
    d = mujoco.MjData(m)
    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    pos = np.zeros((motion.num_frames, m.nbody - 1, 3))
    for t in range(motion.num_frames):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        pos[t] = d.xpos[1:]
    parents = [int(m.body_parentid[b]) - 1 for b in range(1, m.nbody)]
    quat = np.tile([1.0, 0, 0, 0], pos.shape[:2] + (1,))
    return HumanMotion(
        clip_id=clip_id or motion.clip_id,
        fps=motion.fps,
        joint_names=[m.body(b).name for b in range(1, m.nbody)],
        joint_parents=parents,
        joint_pos_m=pos,
        joint_quat_wxyz=quat,
        subject_height_m=1.3,
        metadata={"source": {"file": None, "format": "synthetic"}},
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, g1):
    """out/labels/{sit_demo,stand}.parquet, out/human/sit_demo.parquet, out/retarget/_reports/."""
    from wmlabel.dataset import clip_path
    from wmlabel.motion import save_human_motion, save_labels, save_robot_motion

    root = tmp_path_factory.mktemp("out")
    labels = sit_labels(g1)
    save_labels(labels, clip_path(root / "labels", "sit_demo"))
    save_robot_motion(standing_motion(g1, 20, 50.0, "stand"), clip_path(root / "labels", "stand"))
    save_robot_motion(labels.motion, clip_path(root / "retarget", "sit_demo"))
    save_human_motion(human_of(g1, labels.motion), clip_path(root / "human", "sit_demo"))
    # the retarget report's layout (wmlabel.retarget.quality) plus a per-keypoint (T, n) variant
    report = {
        "clip_id": "sit_demo",
        "keypoint_bodies": ["pelvis", "left_knee"],
        "keypoint_error_mean_m": 0.02,
        "keypoint_error_per_body_mean_m": {"pelvis": 0.01, "left_knee": 0.03},
        "keypoint_error_per_frame_m": np.linspace(0.01, 0.03, T_FRAMES).round(5).tolist(),
        "extra": {"keypoint_error_per_frame_per_body_m": np.full((T_FRAMES, 2), 0.02).tolist()},
    }
    (root / "retarget" / "_reports").mkdir()
    (root / "retarget" / "_reports" / "sit_demo.retarget.json").write_text(json.dumps(report))
    return root, labels


def write_prediction(motion, pred: np.ndarray, path: Path) -> Path:
    """A ``wm_prediction`` file (schemas/wm_prediction.json) of ``pred`` (T, K) for ``motion``."""
    from wmlabel import dataset as wds
    from wmlabel.motion import fixed_list_array

    md = motion.full_metadata()
    md.update(schema="wm_prediction", schema_version=wds.load_schema("wm_prediction").version)
    T = motion.num_frames
    cols = {
        "clip_id": pa.array([motion.clip_id] * T),
        "frame": pa.array(np.arange(T, dtype=np.int32)),
        "time_s": pa.array(motion.time_s),
        "wm_pred": fixed_list_array(pred),
    }
    schema = wds.load_schema("wm_prediction").arrow_schema(wds.dims_from_metadata(md), md)
    return wds.write_table(pa.Table.from_arrays([cols[f.name] for f in schema], schema=schema), path, "wm_prediction")


def test_prediction_files_are_checked(dataset, g1, tmp_path):
    from wmlabel.errors import InputError
    from wmlabel.viz.inputs import load_prediction

    root, labels = dataset
    K = len(g1.joint_names)
    pred = np.random.default_rng(0).random((T_FRAMES, K))
    # a bare Parquet file with the columns is read too, rows put in frame order
    order = np.arange(T_FRAMES)[::-1]
    bare = pa.table(
        {
            "clip_id": ["sit_demo"] * T_FRAMES,
            "frame": order.astype(np.int32),
            "wm_pred": pa.FixedSizeListArray.from_arrays(pa.array(pred[order].reshape(-1).astype(np.float32)), K),
        }
    )
    pq.write_table(bare, tmp_path / "bare.parquet")
    np.testing.assert_allclose(load_prediction(tmp_path / "bare.parquet", "sit_demo", T_FRAMES, K), pred, atol=1e-6)
    with pytest.raises(InputError, match="other"):
        load_prediction(tmp_path / "bare.parquet", "other", T_FRAMES, K)
    short = write_prediction(
        labels.motion.replace(
            root_pos_m=labels.motion.root_pos_m[:10],
            root_quat_wxyz=labels.motion.root_quat_wxyz[:10],
            dof_pos_rad=labels.motion.dof_pos_rad[:10],
            dof_vel_rad_s=None,
        ),
        pred[:10],
        tmp_path / "short.parquet",
    )
    with pytest.raises(InputError, match="10 prediction rows"):
        load_prediction(short, "sit_demo", T_FRAMES, K)


# ---------------------------------------------------------------------------- rrd reader


def read_rrd(path: Path) -> dict[str, dict]:
    """entity -> {"frames": set of frame indices, "static": bool, "batches": [(frames, RecordBatch)]}."""
    import rerun as rr

    out: dict[str, dict] = defaultdict(lambda: {"frames": set(), "static": False, "batches": []})
    for chunk in rr.chunk.RrdReader(path).stream().to_chunks():
        e = out[chunk.entity_path]
        batch = chunk.to_record_batch()
        if chunk.is_static:
            e["static"] = True
            e["batches"].append((None, batch))
        elif "frame" in batch.schema.names:
            frames = batch.column("frame").to_pylist()
            e["frames"].update(frames)
            e["batches"].append((frames, batch))
    return dict(out)


def component_at(entity: dict, component: str, frame: int | None):
    """The value of ``component`` logged at ``frame`` (None: the static value)."""
    for frames, batch in entity["batches"]:
        if component not in batch.schema.names:
            continue
        col = batch.column(component).to_pylist()
        if frames is None and frame is None:
            return col[0]
        if frames is not None and frame in frames:
            return col[frames.index(frame)]
    raise KeyError(f"{component} at {frame}")


def rgb_of(packed: int) -> tuple[int, int, int]:
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


# ---------------------------------------------------------------------------- poses


def test_capsule_poses_match_mujoco_geom_frames(g1):
    from wmlabel.viz.poses import robot_poses

    motion = sit_motion(g1)
    poses = robot_poses(g1, motion)
    caps = poses.capsules
    assert len(caps.names) >= 20 and len(poses.spheres.names) >= 1  # G1: capsule limbs, sphere pelvis/head
    m, d = g1.model, mujoco.MjData(g1.model)
    t = 33
    d.qpos[:] = g1.qpos_from(motion.root_pos_m[t], motion.root_quat_wxyz[t], motion.dof_pos_rad[t])
    mujoco.mj_kinematics(m, d)
    ids = [m.geom(n).id for n in caps.names]
    axis = d.geom_xmat[ids].reshape(-1, 3, 3)[:, :, 2]
    # rerun's capsule runs from its origin along +z: the origin must be MuJoCo's lower cap centre
    start = caps.capsule_start_m()[t]
    np.testing.assert_allclose(start, d.geom_xpos[ids] - axis * m.geom_size[ids, 1:2], atol=1e-9)
    end = start + np.array([_rotate(q, [0, 0, 1]) for q in caps.quat_wxyz[t]]) * 2 * caps.half_length_m[:, None]
    np.testing.assert_allclose(end, d.geom_xpos[ids] + axis * m.geom_size[ids, 1:2], atol=1e-9)
    np.testing.assert_allclose(caps.radius_m, m.geom_size[ids, 0])


def _rotate(q_wxyz, v):
    from wmlabel.rotations import quat_rotate

    return quat_rotate(np.asarray(q_wxyz), np.asarray(v, float))


def test_body_states_follow_joint_of_body_and_pelvis_takes_the_waist(g1):
    from wmlabel.viz.poses import STATE_ACTIVE, STATE_UNLABELLED, STATE_WEIGHTLESS, body_states

    labels = sit_labels(g1)
    states = body_states(g1, labels.wm_target, labels.num_frames)
    m = g1.model
    t_in, t_out = INTERVAL[0] + 2, INTERVAL[0] - 2
    assert states[t_in, m.body("left_wrist_yaw_link").id] == STATE_WEIGHTLESS  # moved by left_elbow
    assert states[t_in, m.body("torso_link").id] == STATE_WEIGHTLESS  # waist_pitch
    assert states[t_in, m.body("left_knee_link").id] == STATE_ACTIVE
    assert states[t_in, m.body("pelvis").id] == STATE_ACTIVE
    assert (states[t_out, 1:] == STATE_ACTIVE).all()
    assert (body_states(g1, None, 3) == STATE_UNLABELLED).all()


# ---------------------------------------------------------------------------- recordings


def test_labels_recording_has_robot_scene_com_and_per_joint_series(dataset, g1, tmp_path):
    from wmlabel.viz.rerun import record_file

    root, labels = dataset
    out = record_file(root / "labels", tmp_path / "sit.rrd", clip="sit_demo")
    ents = read_rrd(out)
    all_frames = set(range(T_FRAMES))
    for e in (
        "/world/robot/capsules",
        "/world/robot/spheres",
        "/world/com",
        "/world/com/projection",
        "/world/contacts/points",
        "/world/contacts/normals",
        "/world/support_polygon",
        "/timeseries/com_height_m",
    ):
        assert ents[e]["frames"] == all_frames, e
    for j in g1.joint_names:
        assert ents[f"/timeseries/wm_target/{j}"]["frames"] == all_frames, j
        assert ents[f"/timeseries/dof_pos_rad/{j}"]["frames"] == all_frames, j
        assert f"/states/joints/{j}" in ents
    assert ents["/world/scene/seat"]["static"] and ents["/world/ground"]["static"]
    # the seat is where the chair preset puts it
    seat = labels.metadata["scene"]["boxes"][0]
    np.testing.assert_allclose(
        component_at(ents["/world/scene/seat"], "Boxes3D:centers", None)[0], seat["center_m"], atol=1e-6
    )
    # the interval lane changes state exactly at its bounds
    lane = ents["/states/weightless_interval"]
    assert {f for f, b in lane["batches"] if f for f in f} == {0, *INTERVAL}
    assert component_at(lane, "StateChange:state", INTERVAL[0]) == ["weightless"]
    # wm_target series carry the labels' values
    assert component_at(ents["/timeseries/wm_target/left_elbow"], "Scalars:scalars", INTERVAL[0] + 1) == [0.0]
    assert component_at(ents["/timeseries/wm_target/left_knee"], "Scalars:scalars", INTERVAL[0] + 1) == [1.0]
    # keypoint errors come from the retarget report of the sibling directory
    kp = ents["/timeseries/keypoint_error_m/keypoint_error_per_frame_m"]
    assert kp["frames"] == all_frames
    assert component_at(kp, "Scalars:scalars", T_FRAMES - 1) == [pytest.approx(0.03)]
    assert (
        ents["/timeseries/keypoint_error_m/extra/keypoint_error_per_frame_per_body_m/left_knee"]["frames"] == all_frames
    )
    assert not any("per_body_mean" in e for e in ents)  # summaries are not time series
    # the CoM is the labels' CoM
    np.testing.assert_allclose(
        component_at(ents["/world/com"], "Points3D:positions", 30)[0], labels.com_pos_m[30], atol=1e-5
    )


def test_library_api_records_the_entities_it_documents(dataset, g1, tmp_path):
    """The low-level API of ``docs/viewer.md`` (all importable from ``wmlabel.viz.rerun``) writes the world,
    the scene, the robot with its labels, and no time series when ``time_series`` is false."""
    from wmlabel.viz.rerun import (
        NORMAL_LENGTH_M,
        log_human_motion,
        log_robot_motion,
        log_scene,
        log_world,
        new_recording,
    )
    from wmlabel.viz.rerun_base import GREEN, ORANGE

    root, labels = dataset
    rec = new_recording("sit_demo")
    rec.save(tmp_path / "api.rrd")
    with rec:
        log_world(rec)
        log_scene(rec, labels.metadata["scene"])
        log_robot_motion(rec, labels.motion, g1, labels=labels, time_series=False)
        log_human_motion(rec, human_of(g1, labels.motion), offset_m=(0.0, 1.0, 0.0))
    del rec
    ents = read_rrd(tmp_path / "api.rrd")
    assert {"/world/robot/capsules", "/world/support_polygon", "/states/weightless_interval"} <= set(ents)
    assert ents["/world/human/joints"]["frames"] == set(range(T_FRAMES)) and ents["/world/scene/seat"]["static"]
    assert not any(e.startswith("/timeseries/dof_pos_rad") for e in ents)
    inside = np.asarray(labels.com_in_support, dtype=bool)
    for t in (int(np.argmax(inside)), int(np.argmin(inside))):  # a frame with P(t) in S(t), one without if any
        want = GREEN if inside[t] else ORANGE
        assert rgb_of(component_at(ents["/world/com/projection"], "Points3D:colors", t)[0]) == want
    # a contact normal is drawn NORMAL_LENGTH_M long along the labels' normal
    t = next(t for t, n in enumerate(labels.contact_normals) if len(n))
    vec = component_at(ents["/world/contacts/normals"], "Arrows3D:vectors", t)[0]
    np.testing.assert_allclose(vec, np.asarray(labels.contact_normals[t][0]) * NORMAL_LENGTH_M, atol=1e-6)


def test_capsule_colours_show_label_states(dataset, g1, tmp_path):
    from wmlabel.viz.poses import STATE_ACTIVE, STATE_COLORS_RGB, STATE_WEIGHTLESS
    from wmlabel.viz.rerun import record_file

    root, _ = dataset
    ents = read_rrd(record_file(root / "labels" / "sit_demo.parquet", tmp_path / "c.rrd"))
    caps = ents["/world/robot/capsules"]
    bodies = component_at(caps, "Capsules3D:labels", None)
    blue, red = tuple(STATE_COLORS_RGB[STATE_ACTIVE]), tuple(STATE_COLORS_RGB[STATE_WEIGHTLESS])
    inside = [rgb_of(c) for c in component_at(caps, "Capsules3D:colors", INTERVAL[0] + 3)]
    outside = [rgb_of(c) for c in component_at(caps, "Capsules3D:colors", 3)]
    by_body = dict(zip(bodies, inside))
    assert by_body["left_elbow_link"] == red and by_body["torso_link"] == red
    assert by_body["left_knee_link"] == blue and by_body["right_hip_yaw_link"] == blue
    assert set(outside) == {blue}
    # capsule positions read back equal the FK lower cap centres (rerun's xyzw written correctly)
    from wmlabel.viz.poses import robot_poses

    poses = robot_poses(g1, sit_motion(g1))
    np.testing.assert_allclose(
        component_at(caps, "Capsules3D:translations", 30), poses.capsules.capsule_start_m()[30], atol=1e-5
    )
    q_xyzw = np.array(component_at(caps, "Capsules3D:quaternions", 30))
    np.testing.assert_allclose(
        np.abs(np.sum(q_xyzw[:, [3, 0, 1, 2]] * poses.capsules.quat_wxyz[30], axis=1)), 1.0, atol=1e-5
    )


def test_unlabelled_motion_is_grey_and_prediction_is_plotted(dataset, g1, tmp_path):
    from wmlabel.viz.poses import STATE_COLORS_RGB, STATE_UNLABELLED
    from wmlabel.viz.rerun import record_file

    root, labels = dataset
    grey = tuple(STATE_COLORS_RGB[STATE_UNLABELLED])
    ents = read_rrd(record_file(root / "labels", tmp_path / "stand.rrd", clip="stand"))
    assert {rgb_of(c) for c in component_at(ents["/world/robot/capsules"], "Capsules3D:colors", 5)} == {grey}
    assert ents["/world/com"]["frames"] == set(range(20))  # CoM from FK when there are no labels
    assert not any(e.startswith("/states") for e in ents)

    K = len(g1.joint_names)
    pred = np.linspace(1.0, 0.0, T_FRAMES)[:, None] * np.ones((1, K))
    pred_file = write_prediction(labels.motion, pred, tmp_path / "pred.parquet")
    ents = read_rrd(record_file(root / "retarget", tmp_path / "pred.rrd", prediction=pred_file))
    assert component_at(ents["/timeseries/wm_pred/left_elbow"], "Scalars:scalars", T_FRAMES - 1) == [pytest.approx(0.0)]
    # no labels: the robot is coloured by the predicted level, fully relaxed = red at the end
    colors = {rgb_of(c) for c in component_at(ents["/world/robot/capsules"], "Capsules3D:colors", T_FRAMES - 1)}
    assert colors == {tuple(STATE_COLORS_RGB[2])}


def test_scripted_motion_shows_the_scene_it_was_made_for(g1, tmp_path):
    from wmlabel.motion import save_robot_motion
    from wmlabel.scene import preset
    from wmlabel.viz.rerun import record_file

    motion = standing_motion(g1, 5, 50.0, "scripted")
    motion.metadata["scripted"] = {"kind": "lean", "scene": preset("wall", side="right").to_dict()}
    ents = read_rrd(record_file(save_robot_motion(motion, tmp_path / "s.parquet"), tmp_path / "s.rrd"))
    assert ents["/world/scene/wall"]["static"]
    center = component_at(ents["/world/scene/wall"], "Boxes3D:centers", None)[0]
    assert center[1] < -0.3  # the right (-y) side


def test_human_input_and_compare_side_by_side(dataset, tmp_path):
    from wmlabel.viz.rerun import COMPARE_OFFSET_M, record_file

    root, labels = dataset
    ents = read_rrd(record_file(root / "human", tmp_path / "h.rrd"))
    assert ents["/world/human/joints"]["frames"] == set(range(T_FRAMES))
    assert ents["/world/human/bones"]["frames"] == set(range(T_FRAMES))
    assert "/world/robot/capsules" not in ents

    ents = read_rrd(record_file(root / "labels", tmp_path / "cmp.rrd", clip="sit_demo", compare=root / "human"))
    human = np.array(component_at(ents["/world/human/joints"], "Points3D:positions", 10))
    robot = np.array(component_at(ents["/world/robot/capsules"], "Capsules3D:translations", 10))
    # the test human is the robot's own skeleton: side by side means shifted by the offset in y only
    assert human[:, 1].mean() - robot[:, 1].mean() == pytest.approx(COMPARE_OFFSET_M[1], abs=0.05)
    assert human[:, 2].max() == pytest.approx(robot[:, 2].max(), abs=0.3)


def test_view_command(dataset, tmp_path):
    from wmlabel.cli import app

    root, _ = dataset
    runner = CliRunner()
    out = tmp_path / "v.rrd"
    r = runner.invoke(
        app, ["view", str(root / "labels"), "--clip", "sit_demo", "--save", str(out), "--compare", str(root / "human")]
    )
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 10_000 and "/world/human/joints" in read_rrd(out)
    r = runner.invoke(app, ["view", str(root / "labels"), "--save", str(tmp_path / "x.rrd")])
    assert r.exit_code == 1 and "--clip" in r.output and "sit_demo" in r.output and "stand" in r.output
    assert not (tmp_path / "x.rrd").exists()
    r = runner.invoke(app, ["view", str(root / "labels"), "--clip", "nope", "--save", str(tmp_path / "x.rrd")])
    assert r.exit_code == 1 and "nope" in r.output
    r = runner.invoke(
        app, ["view", str(root / "labels"), "--clip", "sit_demo"], env={"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    )
    assert r.exit_code == 1 and "--save" in r.output  # headless: no viewer to spawn
    r = runner.invoke(
        app, ["view", str(root / "human"), "--compare", str(root / "human"), "--save", str(tmp_path / "x.rrd")]
    )
    assert r.exit_code == 1 and "robot clip" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.rrd"]  # nothing partial left behind


# ---------------------------------------------------------------------------- plots


def _png(path: Path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(path)[..., :3]


def _share(img: np.ndarray, rgb_hex: str, tol: float = 0.06) -> float:
    target = np.array([int(rgb_hex[i : i + 2], 16) for i in (1, 3, 5)]) / 255.0
    return float((np.abs(img - target).max(axis=-1) < tol).mean())


def test_plot_command_writes_a_labels_figure(dataset, tmp_path):
    from wmlabel.cli import app
    from wmlabel.viz import plot

    root, labels = dataset
    out = tmp_path / "labels.png"
    r = CliRunner().invoke(app, ["plot", str(root / "labels"), "--clip", "sit_demo", "--out", str(out)])
    assert r.exit_code == 0, r.output
    img = _png(out)
    assert img.shape[0] > 900 and img.shape[1] > 1200
    assert img.std() > 0.1  # not blank
    for c in (plot.C_WEIGHTLESS, plot.C_ACTIVE, plot.C_ACTIVE_FAINT, plot.C_SUPPORT):
        assert _share(img, c) > 0.002, c

    # without the pose strip: the lanes alone, whose red/blue areas follow the labels
    lanes = _png(plot.plot_labels(labels, tmp_path / "lanes.png", poses=False))
    assert lanes.shape[0] < img.shape[0] - 200  # the strip of robot snapshots adds height
    n_weightless = int((labels.wm_target < 0.5).sum())
    n_active_in = int(((labels.wm_target >= 0.5) & labels.weightless_interval[:, None]).sum())
    red, blue = _share(lanes, plot.C_WEIGHTLESS), _share(lanes, plot.C_ACTIVE)
    assert red > 0.005 and blue > 0.005
    assert red / blue == pytest.approx(n_weightless / n_active_in, rel=0.25)


def test_snapshot_frames_cover_before_and_inside_the_interval(g1):
    from wmlabel.viz.plot import snapshot_frames

    labels = sit_labels(g1)
    frames = snapshot_frames(labels, 4)
    wl = labels.weightless_interval
    assert frames[0] == 0 and frames[-1] == T_FRAMES - 1 and len(frames) == 4
    assert frames[1] == INTERVAL[0] - 1 and wl[frames[2]] and not wl[frames[1]]


def test_plot_motion_without_labels_and_bad_output(dataset, tmp_path):
    from wmlabel.cli import app

    root, _ = dataset
    out = tmp_path / "m.png"
    r = CliRunner().invoke(app, ["plot", str(root / "retarget"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    img = _png(out)
    assert img.std() > 0.05 and len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
    r = CliRunner().invoke(app, ["plot", str(root / "retarget"), "--out", str(tmp_path / "m.jpg")])
    assert r.exit_code == 1 and ".png" in r.output
