"""Label statistics at a glance: ``wmlabel.annotate.quality`` and ``wmlabel info LABELS``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from wmlabel.annotate import annotate
from wmlabel.annotate.quality import clip_quality, dataset_quality, scene_boxes
from wmlabel.cli import app
from wmlabel.motion import save_labels
from wmlabel.scene.presets import chair
from wmlabel.testing.scripted import scripted_scene, sit_motion, stand_motion

runner = CliRunner()


def _mask(T, runs):
    m = np.zeros(T, dtype=bool)
    for a, b in runs:
        m[a:b] = True
    return m


def test_clip_quality_counts_intervals_and_the_shortest_interval_and_gap():
    fps = 50.0
    interval = _mask(200, [(20, 100), (105, 110), (150, 190)])  # 1.6 s, 0.1 s, 0.8 s; gaps 0.1 s and 0.8 s
    bodies = [["left_ankle_roll_link"]] * 100 + [["pelvis", "left_ankle_roll_link"]] * 100
    q = clip_quality("c", fps, interval, bodies, None)
    assert q["intervals"] == 3 and q["num_frames"] == 200 and q["duration_s"] == pytest.approx(4.0)
    assert q["weightless_fraction"] == pytest.approx(125 / 200)
    assert q["shortest_interval_s"] == pytest.approx(0.1) and q["shortest_gap_s"] == pytest.approx(0.1)
    assert q["interval_s"][1] == pytest.approx([2.1, 2.2])
    assert q["flicker"]
    assert q["contact_bodies"] == {"left_ankle_roll_link": 1.0, "pelvis": 0.5}
    calm = clip_quality("d", fps, _mask(200, [(20, 100)]), bodies, None)
    assert calm["intervals"] == 1 and calm["shortest_gap_s"] is None and not calm["flicker"]
    none = clip_quality("e", fps, np.zeros(50, bool), [[]] * 50, None)
    assert none["intervals"] == 0 and none["shortest_interval_s"] is None and none["contact_bodies"] == {}


def test_scene_boxes_give_the_top_height_of_each_box():
    boxes = scene_boxes(chair(seat_height_m=0.3).to_dict())
    seat = next(b for b in boxes if b["name"] == "seat")
    assert seat["top_m"] == pytest.approx(0.3, abs=1e-9)
    assert scene_boxes(None) == []


def test_dataset_quality_sums_clips_and_names_the_flickering_ones():
    fps = 50.0
    a = clip_quality("a", fps, _mask(100, [(10, 60)]), [["pelvis"]] * 100, chair(seat_height_m=0.25).to_dict())
    b = clip_quality("b", fps, _mask(300, [(0, 5), (100, 200)]), [["torso_link"]] * 300, None)
    c = clip_quality("c", fps, np.zeros(100, bool), [[]] * 100, None)
    d = dataset_quality([a, b, c])
    assert d["clips"] == 3 and d["num_frames"] == 500 and d["intervals"] == 3
    assert d["weightless_fraction"] == pytest.approx((50 + 105) / 500)
    assert d["clips_without_interval"] == ["c"] and d["flickering_clips"] == ["b"]
    assert d["shortest_interval_s"] == pytest.approx(0.1) and d["shortest_gap_s"] == pytest.approx(1.9)
    assert d["contact_bodies"] == {"pelvis": 1, "torso_link": 1} and d["boxes"]["seat"] == 1


def test_info_on_a_labels_folder_prints_clip_and_dataset_statistics(tmp_path, g1):
    sit = sit_motion(g1, 0.25, clip_id="sit")
    save_labels(annotate(sit, g1, scripted_scene(sit)), tmp_path / "sit.parquet")
    stand = stand_motion(g1, 1.0, clip_id="stand")
    save_labels(annotate(stand, g1, scripted_scene(stand)), tmp_path / "stand.parquet")
    res = runner.invoke(app, ["info", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    by_clip = {c["clip_id"]: c for c in out["clips"]}
    assert by_clip["sit"]["intervals"] == 1 and by_clip["stand"]["intervals"] == 0
    assert "pelvis" in by_clip["sit"]["contact_bodies"]
    assert any(abs(b["top_m"] - 0.25) < 1e-6 for b in by_clip["sit"]["boxes"])
    assert out["dataset"]["clips"] == 2 and out["dataset"]["clips_without_interval"] == ["stand"]
    table = runner.invoke(app, ["info", str(tmp_path)])
    assert table.exit_code == 0 and "over all clips" in table.output and "sit" in table.output
    one = runner.invoke(app, ["info", str(tmp_path / "sit.parquet"), "--stats", "--json"])
    assert one.exit_code == 0 and json.loads(one.output)["dataset"]["clips"] == 1
    meta = runner.invoke(app, ["info", str(tmp_path / "sit.parquet")])  # a file without --stats: its metadata
    assert meta.exit_code == 0 and json.loads(meta.output)["schema"] == "labels"


def test_info_stats_skip_a_bad_file_and_exit_1(tmp_path, g1):
    sit = sit_motion(g1, 0.25, clip_id="sit")
    save_labels(annotate(sit, g1, scripted_scene(sit)), tmp_path / "sit.parquet")
    (tmp_path / "broken.parquet").write_bytes(b"not parquet")
    res = runner.invoke(app, ["info", str(tmp_path), "--json"])
    assert res.exit_code == 1
    assert "broken.parquet" in res.output
