"""Scene inference on the built-in demo motions with their scenes hidden: the demo pipeline
(synthetic human motion → G1 retarget → smoothing) labels each clip in its true scene; the same
smoothed motion is then labelled in the scene inferred from it alone, and the two are compared."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmlabel import pipeline

#: the targets of scene inference on the demo motions with their scenes hidden
SEAT_TOL_M = 0.03
INCLINE_TOL_DEG = 10.0
WALL_DISTANCE_TOL_M = 0.05
WALL_ANGLE_TOL_DEG = 10.0
MIN_AGREEMENT = 0.90


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """Demo sit (0.25 m chair), lie (45° bed), elbow and shoulder lean, short clips, at 50 fps."""
    out = tmp_path_factory.mktemp("demo_infer")
    toml = out / "demo.toml"
    toml.write_text(
        'name = "demo-infer-test"\nrobot = "g1_23dof"\noutput = "{pipeline_dir}/run"\n'
        "[demo]\nclips = [\n"
        '  { task = "sit", seat_height_m = 0.25, duration_s = 4.5 },\n'
        '  { task = "lie", incline_deg = 45.0, duration_s = 7.0 },\n'
        '  { task = "lean", contact = "elbow", raise_m = 0.2, duration_s = 5.0 },\n'
        '  { task = "lean", contact = "shoulder", raise_m = 0.2, duration_s = 5.0 },\n'
        "]\n[stages.retarget]\nfps = 50\n[stages.smooth]\n[stages.annotate]\n"
    )
    cfg = pipeline.load_pipeline(toml)
    summary = pipeline.run_pipeline(cfg, executor="local", workers=1)
    assert not summary.failed, summary.errors
    return out / "run"


def _pairs(root):
    from wmlabel.motion import load_labels, load_robot_motion

    for f in sorted((root / "smooth").glob("*.parquet")):
        yield f.stem, load_robot_motion(f), load_labels(root / "labels" / f.name)


def _infer_and_compare(motion, true_labels, profile):
    from wmlabel.annotate import AnnotateConfig, annotate
    from wmlabel.annotate.config import settings_of
    from wmlabel.scene.infer import infer_scene
    from wmlabel.scene.model import Scene
    from wmlabel.testing.scenes import label_agreement

    truth = Scene.from_dict(true_labels.metadata["scene"])
    assert truth.boxes, "the demo clip should carry its true scene"
    scene, report = infer_scene(motion, profile)  # the true scene is not passed: hidden
    cfg = AnnotateConfig.from_dict(settings_of(true_labels.metadata["params"]))
    agree = label_agreement(annotate(motion, profile, truth, cfg), annotate(motion, profile, scene, cfg))
    return truth, scene, agree


def test_demo_sit_seat_height_and_label_agreement(demo_run, g1):
    ((clip, motion, labels),) = [p for p in _pairs(demo_run) if "sit" in p[0]]
    truth, scene, agree = _infer_and_compare(motion, labels, g1)
    seats = [b for b in scene.boxes if b.evidence["role"] == "seat"]
    assert len(scene.boxes) == 1 and len(seats) == 1
    assert abs(seats[0].top_height_m() - truth.box("seat").top_height_m()) < SEAT_TOL_M
    assert agree["interval"] >= MIN_AGREEMENT and agree["joints"] >= MIN_AGREEMENT, agree


def test_demo_lie_back_incline_and_label_agreement(demo_run, g1):
    """Lying back on the 45° bed: the back rest is found at the bed's incline, the seat at its height."""
    from wmlabel.testing.scenes import box_plane

    ((clip, motion, labels),) = [p for p in _pairs(demo_run) if "lie" in p[0]]
    truth, scene, agree = _infer_and_compare(motion, labels, g1)
    backs = [b for b in scene.boxes if b.evidence["role"] == "back"]
    seats = [b for b in scene.boxes if b.evidence["role"] == "seat"]
    assert len(backs) == 1 and len(seats) == 1, [b.name for b in scene.boxes]
    _, n_i = box_plane(backs[0])
    _, n_t = box_plane(truth.box("bed_back"))
    incline_i = math.degrees(math.acos(np.clip(abs(n_i[2]), -1, 1)))
    incline_t = math.degrees(math.acos(np.clip(abs(n_t[2]), -1, 1)))
    assert abs(incline_i - incline_t) < INCLINE_TOL_DEG, (incline_i, incline_t)
    assert abs(seats[0].top_height_m() - truth.box("bed_seat").top_height_m()) < SEAT_TOL_M
    assert agree["interval"] >= MIN_AGREEMENT and agree["joints"] >= MIN_AGREEMENT, agree


@pytest.mark.parametrize("contact", ["elbow", "shoulder"])
def test_demo_lean_wall_plane_and_label_agreement(demo_run, g1, contact):
    """Leaning on the wall: the wall face is found within 5 cm and 10° of the true one."""
    from wmlabel.scene.infer import forward_kinematics
    from wmlabel.testing.scenes import wall_face

    ((clip, motion, labels),) = [p for p in _pairs(demo_run) if f"lean_{contact}" in p[0]]
    truth, scene, agree = _infer_and_compare(motion, labels, g1)
    walls = [b for b in scene.boxes if b.evidence["role"] == "wall"]
    assert len(scene.boxes) == 1 and len(walls) == 1
    centre = np.array([0.0, 0.0, 0.8])
    p_i, n_i = wall_face(walls[0], centre)
    p_t, n_t = wall_face(truth.box("wall"), centre)
    assert math.degrees(math.acos(np.clip(n_i @ n_t, -1, 1))) < WALL_ANGLE_TOL_DEG
    # plane distance: the inferred face's offset from the true face along the true normal
    assert abs(n_t @ (p_i - p_t)) < WALL_DISTANCE_TOL_M, float(n_t @ (p_i - p_t))
    # the inferred face touches the arm as the motion shows it: no arm geom is beyond it
    kin = forward_kinematics(motion, g1)
    ev = walls[0].evidence
    s, e = int(round(ev["start_s"] * motion.fps)), int(round((ev["start_s"] + ev["duration_s"]) * motion.fps))
    reach = (kin.sample_pos_m[s:e] @ -n_i + kin.sample_radius_m).max(axis=1)
    assert np.all(np.abs(reach - (-n_i @ p_i)) < 0.02)
    assert agree["interval"] >= MIN_AGREEMENT and agree["joints"] >= MIN_AGREEMENT, agree
