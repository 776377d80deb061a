"""The built-in demo motions: physically sensible SMPL clips that go through the real ingest path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wmlabel.demo import generate, npz_bytes, write_clip, write_demo_inputs
from wmlabel.demo.body import SmplBody

FPS = 30.0


@pytest.fixture(scope="module")
def clips():
    return {
        "sit": generate("sit", seat_height_m=0.25, duration_s=4.0, fps=FPS),
        "lie": generate("lie", incline_deg=45.0, duration_s=7.0, fps=FPS),
        "lean": generate("lean", contact="elbow", raise_m=0.2, duration_s=5.0, fps=FPS),
    }


def _fk(clip):
    body = SmplBody()
    return body, body.fk(clip.poses, clip.trans)


def test_amass_layout_and_synthetic_provenance(clips, tmp_path):
    from wmlabel.ingest import read_source

    clip, scene = clips["sit"]
    assert clip.poses.shape == (clip.num_frames, 72) and clip.trans.shape == (clip.num_frames, 3)
    path = write_clip(clip, tmp_path / f"{clip.clip_id}.npz")
    with np.load(path) as f:
        assert {"poses", "trans", "betas", "gender", "mocap_framerate"} <= set(f.files)
        assert float(f["mocap_framerate"]) == FPS
        assert json.loads(str(f["provenance"]))["synthetic"] is True
    human = read_source(path)[0]
    assert human.num_frames == clip.num_frames and human.fps == FPS
    # the ingest path sees an upright subject: head well above the pelvis, floor at z = 0
    head, pelvis = human.joint_index("head"), human.joint_index("pelvis")
    assert np.all(human.joint_pos_m[:, head, 2] > human.joint_pos_m[:, pelvis, 2] + 0.3)
    assert scene.frame == "robot" and scene.box("seat").top_height_m() == pytest.approx(0.25)


def test_npz_is_byte_deterministic(clips, tmp_path):
    clip, _ = clips["lean"]
    assert npz_bytes(clip) == npz_bytes(generate("lean", contact="elbow", raise_m=0.2, duration_s=5.0, fps=FPS)[0])
    p = write_clip(clip, tmp_path / "a.npz")
    mtime = p.stat().st_mtime_ns
    write_clip(clip, p)  # identical content: file left untouched
    assert p.stat().st_mtime_ns == mtime


@pytest.mark.parametrize("task", ["sit", "lie", "lean"])
def test_feet_planted_flat_and_above_ground(clips, task):
    clip, _ = clips[task]
    body, pos = _fk(clip)
    planted = ["left"] if task == "lean" else ["left", "right"]
    for side in planted:
        a = pos[:, body.idx(f"{side}_ankle")]
        assert np.ptp(a, axis=0).max() < 1e-6  # pinned: no skating
        # flat foot: the toe joint stays at its rest height relative to the ankle
        toe = pos[:, body.idx(f"{side}_foot")]
        assert np.ptp(toe[:, 2] - a[:, 2]) < 2e-3
    # no ground penetration: every ankle stays at or above its planted height
    for side in ("left", "right"):
        z = pos[:, body.idx(f"{side}_ankle"), 2]
        assert z.min() >= z[0] - 1e-3
    # smooth timing: joint speeds bounded (no jumps), at rest at both ends
    vel = np.linalg.norm(np.diff(pos, axis=0), axis=-1) * FPS  # m/s per joint
    assert vel.max() < 2.5
    assert vel[:3].max() < 0.05 and vel[-3:].max() < 0.05


def test_lean_lifts_the_free_foot_by_the_parameter(clips):
    clip, _ = clips["lean"]
    body, pos = _fk(clip)
    r = body.idx("right_ankle")
    rise_human = pos[-1, r, 2] - pos[0, r, 2]
    # designed through the retarget's limb scale (0.8): 0.2 m for the robot is 0.25 m for the human
    assert rise_human == pytest.approx(0.2 / 0.8, abs=0.01)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="seat_height_m"):
        generate("sit", seat_height_m=2.0)
    with pytest.raises(ValueError, match="contact"):
        generate("lean", contact="knee")
    with pytest.raises(ValueError, match="no parameter"):
        generate("lie", height=3)
    with pytest.raises(ValueError, match="unknown demo task"):
        generate("dance")


def test_write_demo_inputs_returns_scene_and_provenance(tmp_path):
    out = write_demo_inputs([{"task": "sit", "seat_height_m": 0.3, "duration_s": 4.0, "fps": FPS}], tmp_path)
    ((path, scene, prov),) = out
    assert path.is_file() and path.suffix == ".npz"
    assert scene.source["preset"] == "chair" and scene.source["params"]["seat_height_m"] == 0.3
    assert prov["synthetic"] and prov["task"] == "sit"


def _label(task, **params):
    """Generate → write → ingest → retarget (50 fps) → smooth → annotate, in process."""
    from wmlabel.annotate import annotate
    from wmlabel.robots import get_profile

    prof = get_profile("g1_23dof")
    smoothed, scene = _robot(task, **params)
    lab = annotate(smoothed, prof, scene)
    names = list(prof.joint_names)
    states = [
        frozenset(n for n, a in zip(names, lab.joint_active[t]) if a) for t in np.flatnonzero(lab.weightless_interval)
    ]
    return lab, states


@pytest.mark.parametrize("seat", [0.20, 0.30])
def test_sit_other_paper_seat_heights_free_the_legs(seat):
    lab, states = _label("sit", seat_height_m=seat, duration_s=4.0)
    assert states and sum(s == {"waist_yaw"} for s in states) > 0.5 * len(states)


def test_elbow_lean_contact_comes_before_the_com_leaves_the_foot():
    """One-leg stance first (CoM over the G1's left sole), then the elbow meets the wall, then the CoM
    leaves the foot: one interval, the paper's lean joint set throughout."""
    lab, states = _label("lean", contact="elbow", raise_m=0.2, duration_s=5.0)
    from wmlabel.annotate import segments

    (seg,) = segments(lab.weightless_interval)
    before = range(seg[0] - 10, seg[0])
    assert all(lab.com_in_support[t] or "left_elbow_link" in lab.contact_bodies[t] for t in before)
    one_leg = [t for t in range(seg[0]) if lab.contact_bodies[t] == ["left_ankle_roll_link"]]
    assert len(one_leg) > 10 and all(lab.com_in_support[t] for t in one_leg)
    assert len(set(states)) == 1


def test_shoulder_lean_keeps_the_elbow_weightless():
    lab, states = _label("lean", contact="shoulder", raise_m=0.2, duration_s=5.0)
    want = frozenset(
        {"left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "waist_yaw", "waist_roll", "waist_pitch"}
        | {f"left_{j}" for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")}
    )
    assert states and sum(s == want for s in states) > 0.9 * len(states)
    last = np.flatnonzero(lab.weightless_interval)[-1]
    assert "left_shoulder_yaw_link" in lab.contact_bodies[last] and "left_elbow_link" not in lab.contact_bodies[last]


# ---------------------------------------------------------------------------- physical consistency
#: deepest (m) any robot collision geom may be inside a scene box after retarget + smooth. The designs
#: press the pelvis sphere SEAT_PRESS_M (1.5 cm) into the seat, the back BACK_PRESS_M (0.5 cm) into the
#: back rest and the arm 1 cm into the wall, so that contacts survive IK error; the tolerance adds IK
#: and smoothing error on top and equals annotate's contact distance (2 cm). A design that misses its
#: scene (an elbow 10 cm inside the wall, a head inside the back rest) fails by far.
PENETRATION_TOL_M = 0.02


def _robot(task, **params):
    """Generate → write → ingest → retarget (50 fps) → smooth: (smoothed RobotMotion, scene)."""
    import tempfile
    from pathlib import Path

    from wmlabel.ingest import read_source
    from wmlabel.retarget import retarget
    from wmlabel.robots import get_profile
    from wmlabel.smooth import smooth

    prof = get_profile("g1_23dof")
    clip, scene = generate(task, fps=FPS, **params)
    with tempfile.TemporaryDirectory() as d:
        human = read_source(write_clip(clip, Path(d) / f"{clip.clip_id}.npz"))[0]
    robot, _ = retarget(human, prof, fps=50.0)
    smoothed, _ = smooth(robot, prof)
    return smoothed, scene


def _box_distances(motion, scene, profile):
    """Signed distances (m, negative = penetration) per frame, robot collision geom and scene box, from
    ``mujoco.mj_geomDistance``: (T, G, B) array, robot geom names, box names. Distances beyond 5 cm
    are reported as 5 cm (the search bound); deep penetrations saturate near the box's half-thickness,
    still far past the tolerance."""
    import mujoco

    from wmlabel.scene.model import build_model, scene_geom_ids

    m = build_model(profile, scene)
    d = mujoco.MjData(m)
    scene_geoms = scene_geom_ids(m)
    boxes = [g for g, n in scene_geoms.items() if n != "ground"]
    robot = [g for g in range(m.ngeom) if g not in scene_geoms and m.geom_contype[g]]
    qpos = np.tile(m.qpos0, (motion.num_frames, 1))
    qpos[:, :3], qpos[:, 3:7] = motion.root_pos_m, motion.root_quat_wxyz
    qpos[:, profile.qpos_adr] = motion.dof_pos_rad
    out = np.empty((motion.num_frames, len(robot), len(boxes)))
    fromto = np.zeros(6)
    for t in range(motion.num_frames):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        for i, g in enumerate(robot):
            for k, b in enumerate(boxes):
                out[t, i, k] = mujoco.mj_geomDistance(m, d, g, b, 0.05, fromto)
    return out, [m.geom(g).name for g in robot], [scene_geoms[b] for b in boxes]


# (task, params, robot geoms that must rest on the named box at the end: within the contact distance)
_SCENE_CASES = {
    "sit_25cm": ("sit", {"seat_height_m": 0.25, "duration_s": 4.0}, ["pelvis"], "seat"),
    "lie_00deg": ("lie", {"incline_deg": 0.0, "duration_s": 7.0}, ["torso"], "bed_back"),
    "lie_45deg": ("lie", {"incline_deg": 45.0, "duration_s": 7.0}, ["torso"], "bed_back"),
    "lie_90deg": ("lie", {"incline_deg": 90.0, "duration_s": 7.0}, ["torso"], "bed_back"),
    "lean_elbow": ("lean", {"contact": "elbow", "raise_m": 0.2, "duration_s": 5.0}, ["left_elbow_yaw"], "wall"),
    "lean_shoulder": (
        "lean",
        {"contact": "shoulder", "raise_m": 0.2, "duration_s": 5.0},
        ["left_shoulder_yaw"],
        "wall",
    ),
}


@pytest.mark.parametrize("case", list(_SCENE_CASES))
def test_retargeted_body_rests_on_its_scene_without_sinking_into_it(case, g1):
    """After retarget + smooth the G1 touches its support at the end (sits on the seat, lays its back
    on the back rest at the bed's incline, leans its elbow/shoulder on the wall) and no collision geom
    is ever deeper than PENETRATION_TOL_M inside any scene box."""
    task, params, resting, box = _SCENE_CASES[case]
    motion, scene = _robot(task, **params)
    dist, geoms, boxes = _box_distances(motion, scene, g1)
    t, i, k = np.unravel_index(np.argmin(dist), dist.shape)
    assert dist[t, i, k] > -PENETRATION_TOL_M, (
        f"{geoms[i]} is {-dist[t, i, k] * 100:.1f} cm inside {boxes[k]} at frame {t}"
    )
    end = dist[-1, [geoms.index(g) for g in resting], boxes.index(box)]
    assert np.all(end < 0.02), f"{resting} end {end} m from {box}: not resting on it"
    if task == "lie":  # the back lies along the back rest: at the bed's incline, not just touching it
        assert _torso_angle_to_plane_deg(motion, scene.box(box), g1) < 10.0


def _torso_angle_to_plane_deg(motion, box, profile):
    """Angle (°) between the G1 torso's long (z) axis at the last frame and the box's top face."""
    import mujoco

    m = profile.model
    d = mujoco.MjData(m)
    d.qpos[:3], d.qpos[3:7] = motion.root_pos_m[-1], motion.root_quat_wxyz[-1]
    d.qpos[profile.qpos_adr] = motion.dof_pos_rad[-1]
    mujoco.mj_kinematics(m, d)
    z = d.xmat[m.body("torso_link").id].reshape(3, 3)[:, 2]
    n = box.rotation_matrix()[:, 2]
    return float(np.degrees(np.arcsin(min(1.0, abs(z @ n)))))
