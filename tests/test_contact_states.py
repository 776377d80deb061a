"""Contact states with hysteresis and minimum durations, and one weightless interval per real sit."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file
from typer.testing import CliRunner

from wmlabel.annotate import AnnotateConfig, annotate
from wmlabel.errors import InputError
from wmlabel.geometry import hysteresis, min_duration, runs_of_true
from wmlabel.testing.scripted import scripted_scene, sit_motion


def _loop_hysteresis(on, off):
    state, cur = [], False
    for a, b in zip(on, off):
        cur = (not b) if cur else bool(a)
        state.append(cur)
    return np.array(state)


def test_hysteresis_holds_a_state_between_the_two_thresholds():
    d = np.array([0.05, 0.015, 0.03, 0.035, 0.015, 0.045, 0.03, 0.01, 0.03])  # distance hovering about 0.02
    state = hysteresis(d <= 0.02, d > 0.04)
    # a single threshold at 0.02 would switch 6 times; the release at 0.04 leaves two contacts
    assert state.tolist() == [False, True, True, True, True, False, False, True, True]


def test_hysteresis_vectorised_over_columns_matches_the_frame_loop():
    rng = np.random.default_rng(3)
    d = rng.uniform(0.0, 0.06, size=(200, 7))
    on, off = d <= 0.02, d > 0.04
    got = hysteresis(on, off)
    for b in range(d.shape[1]):
        np.testing.assert_array_equal(got[:, b], _loop_hysteresis(on[:, b], off[:, b]))
    assert hysteresis(np.zeros(0, bool), np.zeros(0, bool)).shape == (0,)
    with pytest.raises(ValueError):
        hysteresis(np.zeros(3, bool), np.zeros(4, bool))


def test_min_duration_fills_short_gaps_then_drops_short_runs_per_column():
    m = np.zeros((20, 2), bool)
    m[2:4, 0] = True  # 2-frame run: dropped
    m[8:12, 0] = True
    m[13:18, 0] = True  # 1-frame gap at 12: filled
    m[0:2, 1] = True  # at the clip's start, judged by its visible length: dropped
    m[5:20, 1] = True
    out = min_duration(m, 3)
    assert runs_of_true(out[:, 0]) == [(8, 18)]
    assert runs_of_true(out[:, 1]) == [(5, 20)]  # the gap 2..5 is 3 frames: kept
    np.testing.assert_array_equal(min_duration(m, 1), m)


def _settling_sit(g1):
    """The scripted sit-down, with the pelvis bobbing above the seat once seated: 6 frames (0.12 s) 8 mm above it,
    6 frames 32 mm above it, so the raw contact (within 2 cm) flickers in runs longer than the contact filter."""
    m = sit_motion(g1, 0.25)
    root = m.root_pos_m.copy()
    t = np.arange(100, m.num_frames)
    root[t, 2] += np.where(((t - 100) // 6) % 2 == 0, 0.011, 0.035)
    return m.replace(root_pos_m=root)


def test_contact_hysteresis_makes_a_settling_sit_one_interval(g1):
    m = _settling_sit(g1)
    scene = scripted_scene(sit_motion(g1, 0.25))
    lab = annotate(m, g1, scene)
    assert len(runs_of_true(lab.weightless_interval)) == 1
    # the raw per-frame contacts keep the flicker for inspection
    raw_pelvis = np.array(["pelvis" in b for b in lab.contact_bodies_raw])
    assert len(runs_of_true(raw_pelvis[100:])) >= 3
    held_pelvis = np.array(["pelvis" in b for b in lab.contact_bodies])
    assert held_pelvis[100:].all()
    # a single threshold (release = contact distance) and no interval filter splits it
    plain = annotate(m, g1, scene, AnnotateConfig(contact_release_distance_m=0.02, min_interval_duration_s=0.0))
    assert len(runs_of_true(plain.weightless_interval)) >= 3


def test_interval_minimum_duration_removes_short_pieces_and_gaps(g1):
    m = sit_motion(g1, 0.25)
    scene = scripted_scene(m)
    cfg = AnnotateConfig(min_interval_duration_s=0.0)
    base = annotate(m, g1, scene, cfg)
    ((s, e),) = runs_of_true(base.weightless_interval)
    # cut the seated frames into a 0.1 s piece, a 0.06 s gap and the rest by lifting the robot off the seat
    root = m.root_pos_m.copy()
    root[s + 5 : s + 8, 2] += 0.2
    root[s + 13 : s + 40, 2] += 0.2
    lifted = m.replace(root_pos_m=root)
    raw = annotate(lifted, g1, scene, AnnotateConfig(min_interval_duration_s=0.0, min_contact_duration_s=0.0))
    assert len(runs_of_true(raw.weightless_interval)) >= 3
    lab = annotate(lifted, g1, scene, AnnotateConfig(min_contact_duration_s=0.0))
    runs = runs_of_true(lab.weightless_interval)
    n_min = round(0.2 * m.fps)
    assert all(b - a >= n_min for a, b in runs)
    gaps = [(b0, a1) for (_, b0), (a1, _) in zip(runs, runs[1:])]
    assert all(a1 - b0 >= n_min for b0, a1 in gaps)
    np.testing.assert_array_equal(lab.weightless_interval_raw, raw.weightless_interval)


def test_release_distance_below_contact_distance_is_refused():
    with pytest.raises(InputError, match="contact_release_distance_m"):
        AnnotateConfig(contact_distance_m=0.03, contact_release_distance_m=0.02)
    with pytest.raises(InputError, match="min_interval_duration_s"):
        AnnotateConfig(min_interval_duration_s=-1.0)


def test_real_sit_down_is_one_interval_without_short_pieces_or_gaps(tmp_path):
    """CMU subject 75 trial 17 (stand, sit on a low seat, stand up) through retarget, smooth, annotate --scene
    infer: one weightless interval, at least 0.2 s long, legs weightless, ending as the person stands."""
    from wmlabel.cli import app
    from wmlabel.motion import load_labels

    bvh = shared_file("cmu_75_17.bvh")
    runner = CliRunner()
    for args in (
        ["retarget", str(bvh), "--out", str(tmp_path / "r")],
        ["smooth", str(tmp_path / "r"), "--out", str(tmp_path / "s")],
        ["annotate", str(tmp_path / "s"), "--scene", "infer", "--out", str(tmp_path / "l")],
    ):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
    lab = load_labels(tmp_path / "l" / "cmu_75_17.parquet")
    fps = lab.motion.fps
    runs = runs_of_true(lab.weightless_interval)
    assert len(runs) == 1
    ((a, b),) = runs
    assert (b - a) / fps >= 1.0  # the person sits for over a second
    assert 0.5 < a / fps < 1.2 and 1.7 < b / fps < 2.4  # sits at ~0.8 s, stands up at ~2 s
    assert any("pelvis" in bodies for bodies in lab.contact_bodies[a:b])
    names = lab.motion.joint_names
    seated = lab.wm_target[(a + b) // 2]
    assert seated[names.index("left_knee")] == 0 and seated[names.index("waist_yaw")] == 1
    assert len(lab.contact_bodies_raw) == lab.num_frames and lab.weightless_interval_raw.shape == (lab.num_frames,)


def test_labels_of_schema_1_0_without_the_raw_columns_still_load(tmp_path, g1):
    import json

    import pyarrow.parquet as pq

    from wmlabel import dataset as wds
    from wmlabel.motion import load_labels, save_labels

    m = sit_motion(g1, 0.25)
    lab = annotate(m, g1, scripted_scene(m))
    path = save_labels(lab, tmp_path / "new.parquet")
    table = pq.read_table(path)
    assert {"contact_bodies_raw", "weightless_interval_raw"} <= set(table.column_names)
    md = wds.read_metadata(path)
    md["schema_version"] = "1.0.0"
    old = table.drop_columns(["contact_bodies_raw", "weightless_interval_raw"])
    old = old.replace_schema_metadata({wds.METADATA_KEY: json.dumps(md).encode()})
    pq.write_table(old, tmp_path / "old.parquet")
    back = load_labels(tmp_path / "old.parquet")
    assert back.contact_bodies_raw is None and back.weightless_interval_raw is None
    np.testing.assert_array_equal(back.weightless_interval, lab.weightless_interval)
    # written again, the filtered columns stand in for the raw ones
    again = load_labels(save_labels(back, tmp_path / "again.parquet"))
    np.testing.assert_array_equal(again.weightless_interval_raw, lab.weightless_interval)
