"""Scene inference from motion (wmlabel.scene.infer): seats, backs and walls from resting bodies.

Motions: helper scripted robot motions (wmlabel.testing.scripted) with their true scenes hidden,
plus a shoulder lean and a walking clip built here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmlabel.errors import InputError
from wmlabel.scene.infer import InferConfig, forward_kinematics, infer_scene, rest_intervals
from wmlabel.scene.model import Scene
from wmlabel.scene.resolve import resolve_scene
from wmlabel.testing import scripted as S
from wmlabel.testing.scenes import box_plane, label_agreement, wall_face


def _roles(scene: Scene) -> list[str]:
    return sorted(b.evidence["role"] for b in scene.boxes)


def shoulder_lean(profile):
    """The scripted lean with the wall-side forearm folded in (the shoulder is the outermost point),
    and the wall placed where the shoulder meets it (3 mm press)."""
    from wmlabel.scene.presets import wall

    m = S.lean_motion(profile, "left")
    J = list(profile.joint_names)
    d = m.dof_pos_rad.copy()
    w = (d[:, J.index("left_elbow")] - 0.6) / 0.9  # the lean's progress, 0 → 1
    d[:, J.index("left_shoulder_yaw")] = -1.57 * w
    d[:, J.index("left_elbow")] = 0.6
    m2 = m.replace(dof_pos_rad=d, dof_vel_rad_s=None)
    k = forward_kinematics(m2, profile)
    reach = max(float(k.capsule_ends_m[-1, g][:, 1].max() + k.geom_radius_m[g]) for g in range(len(k.geom_names)))
    md = dict(m2.metadata)
    md["scripted"] = dict(md["scripted"], scene=wall(distance_m=reach - 0.003, side="left").to_dict())
    return m2.replace(metadata=md)


def walking(profile, seconds: float = 3.0, fps: float = 50.0):
    """Walking-like clip: the root moves at 0.8 m/s, legs and arms swing at 1 Hz."""
    from wmlabel.motion import RobotMotion

    T = int(seconds * fps)
    t = np.arange(T) / fps
    J = list(profile.joint_names)
    dof = np.tile(profile.default_pose_rad, (T, 1))
    sw = 0.4 * np.sin(2 * math.pi * t)
    dof[:, J.index("left_hip_pitch")] += sw
    dof[:, J.index("right_hip_pitch")] -= sw
    dof[:, J.index("left_shoulder_pitch")] -= sw
    dof[:, J.index("right_shoulder_pitch")] += sw
    root = np.stack([0.8 * t, np.zeros(T), np.full(T, profile.default_root_height_m)], axis=1)
    return RobotMotion(
        "walk",
        fps,
        profile.name,
        J,
        root,
        np.tile([1.0, 0, 0, 0], (T, 1)),
        dof,
        metadata={"source": {"format": "synthetic"}},
    )


def _truth(motion) -> Scene:
    return Scene.from_dict(motion.metadata["scripted"]["scene"])


def test_rest_intervals_threshold_duration_and_gaps():
    cfg = InferConfig(rest_speed_threshold_m_s=0.05, min_rest_duration_s=0.4, max_rest_gap_s=0.1)
    speed = np.ones(100)
    speed[10:40] = 0.01  # 0.6 s rest at 50 fps
    speed[24:27] = 0.2  # 3-frame blip inside: bridged
    speed[60:75] = 0.01  # 0.3 s: too short
    assert rest_intervals(speed, 50.0, cfg) == [(10, 40)]


@pytest.mark.parametrize("motion_fn", ["stand", "walk"])
def test_standing_or_walking_infers_nothing(g1, motion_fn):
    m = S.stand_motion(g1, duration_s=2.0) if motion_fn == "stand" else walking(g1)
    scene, report = infer_scene(m, g1)
    assert scene.boxes == []
    assert all(not r["accepted"] for r in report)
    assert scene.source["method"] == "infer" and len(scene.source["rejected"]) == len(report)


@pytest.mark.parametrize("height", [0.20, 0.30])
def test_seat_height_recovered_from_a_sit(g1, height):
    m = S.sit_motion(g1, seat_height_m=height)
    scene, report = infer_scene(m, g1)
    assert _roles(scene) == ["seat"]
    seat = scene.boxes[0]
    assert abs(seat.top_height_m() - height) < 0.03
    ev = seat.evidence
    assert {"body", "start_s", "duration_s", "residual_m", "confidence"} <= set(ev)
    assert ev["confidence"] >= InferConfig().confidence_threshold
    assert ev["start_s"] >= 1.5  # the rest starts once seated, not while standing
    # the seat box stands on the ground and is level
    assert abs(min(seat.corners_m()[:, 2])) < 1e-6
    assert np.allclose(box_plane(seat)[1], [0, 0, 1], atol=1e-6)


def test_seat_from_inferred_scene_agrees_with_true_scene_labels(g1):
    from wmlabel.annotate import annotate

    m = S.sit_motion(g1, seat_height_m=0.25)
    scene, _ = infer_scene(m, g1)
    agree = label_agreement(annotate(m, g1, _truth(m)), annotate(m, g1, scene))
    assert agree["interval"] >= 0.9
    # joints: the scripted sit's hands sink into the true chair beside the hips; the inferred
    # seat keeps clear of them, so the arms' states differ while seated (see docs)
    assert agree["joints"] >= 0.75


def test_wall_recovered_from_a_shoulder_lean_and_labels_agree(g1):
    from wmlabel.annotate import annotate

    m = shoulder_lean(g1)
    truth = _truth(m)
    scene, _ = infer_scene(m, g1)
    assert _roles(scene) == ["wall"]
    wall = scene.boxes[0]
    centre = np.array([0.0, 0.0, 0.8])
    p_i, n_i = wall_face(wall, centre)
    p_t, n_t = wall_face(truth.boxes[0], centre)
    assert math.degrees(math.acos(np.clip(n_i @ n_t, -1, 1))) < 10.0
    assert abs(n_t @ (p_i - p_t)) < 0.05  # inferred face point lies on the true wall plane
    assert wall.evidence["body"] in ("left_shoulder_yaw_link", "left_elbow_link")  # the upper arm meets the wall
    agree = label_agreement(annotate(m, g1, truth), annotate(m, g1, scene))
    assert agree["interval"] >= 0.9 and agree["joints"] >= 0.9


def test_lie_gives_seat_and_reclined_back(g1):
    m = S.lie_motion(g1, incline_deg=45.0)
    scene, _ = infer_scene(m, g1)
    assert _roles(scene) == ["back", "seat"]
    seat = next(b for b in scene.boxes if b.evidence["role"] == "seat")
    back = next(b for b in scene.boxes if b.evidence["role"] == "back")
    assert abs(seat.top_height_m() - 0.30) < 0.03
    incline = math.degrees(math.acos(box_plane(back)[1][2]))
    assert abs(incline - back.evidence["incline_deg"]) < 1e-3
    # the scripted lie's torso meets the 45° back at its lower end only (the trunk lies ~11° flatter),
    # so the tangent plane of the torso is what the motion shows
    assert 25.0 < incline < 50.0


def test_low_confidence_candidates_are_reported_not_used(g1):
    m = S.sit_motion(g1, seat_height_m=0.25)
    cfg = InferConfig(full_confidence_duration_s=10.0)  # a 1 s rest now scores 0.1
    scene, report = infer_scene(m, g1, cfg)
    assert scene.boxes == []
    seat = [r for r in report if r["role"] == "seat" and "box" in r]
    assert seat and all(not r["accepted"] and r["confidence"] < cfg.confidence_threshold for r in seat)
    assert any(r["role"] == "seat" and "confidence" in r["reason"] for r in scene.source["rejected"])


def test_resolve_scene_and_file_round_trip(g1, tmp_path):
    from wmlabel.annotate import annotate
    from wmlabel.scene.io import load_scene, save_scene

    m = S.sit_motion(g1, seat_height_m=0.25)
    scene, report = resolve_scene("infer", m, g1)
    assert report is not None and _roles(scene) == ["seat"]
    preset, none = resolve_scene("chair:seat_height_m=0.3", m, g1)
    assert none is None and preset.boxes[0].top_height_m() == pytest.approx(0.3)
    with pytest.raises(InputError):
        load_scene("infer")  # inference needs a motion: only resolve_scene does it
    path = save_scene(scene, tmp_path / "inferred.toml")
    back = load_scene(path)
    assert np.allclose(back.boxes[0].center_m, scene.boxes[0].center_m)
    assert back.boxes[0].evidence["confidence"] == scene.boxes[0].evidence["confidence"]
    la, lb = annotate(m, g1, scene), annotate(m, g1, back)
    assert np.array_equal(la.joint_active, lb.joint_active)
    assert la.metadata["scene"]["source"]["method"] == "infer"


def test_bad_input_is_refused(g1):
    m = S.stand_motion(g1, duration_s=0.5)
    bad = m.replace(root_pos_m=np.full_like(m.root_pos_m, np.nan))
    with pytest.raises(InputError):
        infer_scene(bad, g1)
    with pytest.raises(InputError):
        InferConfig(confidence_threshold=1.5)
    with pytest.raises(InputError):
        InferConfig.from_dict({"no_such_setting": 1})


def test_scene_infer_command_writes_scene_and_report(g1, tmp_path):
    import json

    from typer.testing import CliRunner

    from wmlabel.cli import app
    from wmlabel.motion import save_robot_motion
    from wmlabel.scene.io import load_scene

    src = tmp_path / "in"
    save_robot_motion(S.sit_motion(g1, seat_height_m=0.3, clip_id="sit30"), src / "sit30.parquet")
    out = tmp_path / "scene.toml"
    res = CliRunner().invoke(app, ["scene", "infer", str(src / "sit30.parquet"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    scene = load_scene(out)
    assert [b.evidence["role"] for b in scene.boxes] == ["seat"]
    assert abs(scene.boxes[0].top_height_m() - 0.3) < 0.03
    report = json.loads((tmp_path / "_reports" / "sit30.scene_infer.json").read_text())
    assert any(c["accepted"] for c in report["candidates"]) and any(not c["accepted"] for c in report["candidates"])
    # a bad input: one-line error, exit 1, nothing written
    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet")
    res = CliRunner().invoke(app, ["scene", "infer", str(bad), "--out", str(tmp_path / "bad.toml")])
    assert res.exit_code == 1 and not (tmp_path / "bad.toml").exists()


def test_annotate_command_with_scene_infer(g1, tmp_path):
    from typer.testing import CliRunner

    from wmlabel.cli import app
    from wmlabel.motion import load_labels, save_robot_motion

    src = tmp_path / "in"
    save_robot_motion(S.sit_motion(g1, seat_height_m=0.25, clip_id="sit25"), src / "sit25.parquet")
    save_robot_motion(S.stand_motion(g1, duration_s=1.0, clip_id="stand"), src / "stand.parquet")
    res = CliRunner().invoke(app, ["annotate", str(src), "--scene", "infer", "--out", str(tmp_path / "labels")])
    assert res.exit_code == 0, res.output
    sit = load_labels(tmp_path / "labels" / "sit25.parquet")
    stand = load_labels(tmp_path / "labels" / "stand.parquet")
    assert [b["name"] for b in sit.metadata["scene"]["boxes"]] == ["seat"] and sit.weightless_interval.any()
    assert stand.metadata["scene"]["boxes"] == [] and not stand.weightless_interval.any()
    assert (tmp_path / "labels" / "_reports" / "sit25.scene_infer.json").is_file()
