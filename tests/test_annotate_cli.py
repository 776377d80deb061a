"""``wmlabel annotate`` and ``wmlabel scene`` on the command line."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from wmlabel.cli import app
from wmlabel.motion import load_labels, save_robot_motion
from wmlabel.testing.scripted import sit_motion, stand_motion

runner = CliRunner()


def _parquets(d):
    return sorted(p.name for p in d.glob("*.parquet")) if d.exists() else []


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, g1):
    d = tmp_path_factory.mktemp("motions")
    save_robot_motion(sit_motion(g1, 0.25, clip_id="sit025"), d / "sit025.parquet")
    save_robot_motion(stand_motion(g1, 1.0, clip_id="stand"), d / "stand.parquet")
    return d


def test_annotate_writes_labels_and_prints_the_summary(tmp_path, inputs):
    out = tmp_path / "labels"
    res = runner.invoke(app, ["annotate", str(inputs), "--scene", "chair:seat_height_m=0.25", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert _parquets(out) == ["sit025.parquet", "stand.parquet"]
    lab = load_labels(out / "sit025.parquet")
    assert lab.weightless_interval.any()
    assert lab.metadata["scene"]["source"]["params"]["seat_height_m"] == 0.25
    assert "sit025" in res.output and "weightless %" in res.output
    for clip in ("sit025", "stand"):  # one summary report per clip, as the pipeline writes it
        report = json.loads((out / "_reports" / f"{clip}.annotate.json").read_text())
        assert report["clip_id"] == clip and report["file"] == str(out / f"{clip}.parquet")
        assert (
            report["weightless_fraction"]
            == load_labels(out / f"{clip}.parquet").metadata["summary"]["weightless_fraction"]
        )
    # contact rule: the legs stay active
    out2 = tmp_path / "labels_contact"
    res = runner.invoke(
        app,
        [
            "annotate",
            str(inputs / "sit025.parquet"),
            "--scene",
            "chair:seat_height_m=0.25",
            "--out",
            str(out2),
            "--support-rule",
            "contact",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "left_knee" not in load_labels(out2 / "sit025.parquet").metadata["summary"]["joints_ever_weightless"]
    assert "left_knee" in lab.metadata["summary"]["joints_ever_weightless"]


def test_annotate_reuses_the_scene_stored_in_a_labels_file(tmp_path, inputs):
    first = tmp_path / "a"
    assert (
        runner.invoke(
            app,
            ["annotate", str(inputs / "sit025.parquet"), "--scene", "chair:seat_height_m=0.25", "--out", str(first)],
        ).exit_code
        == 0
    )
    second = tmp_path / "b"
    res = runner.invoke(app, ["annotate", str(first / "sit025.parquet"), "--out", str(second)])
    assert res.exit_code == 0, res.output
    assert (
        load_labels(second / "sit025.parquet").metadata["summary"]["segments"]
        == load_labels(first / "sit025.parquet").metadata["summary"]["segments"]
    )
    res = runner.invoke(app, ["annotate", str(inputs / "stand.parquet"), "--out", str(tmp_path / "c")])
    assert res.exit_code == 1 and "pass --scene" in res.output


def test_mismatched_robot_is_refused_and_nothing_written(tmp_path, g1_29):
    d = tmp_path / "in"
    save_robot_motion(stand_motion(g1_29, 0.5, clip_id="other"), d / "other.parquet")
    out = tmp_path / "out"
    res = runner.invoke(app, ["annotate", str(d), "--scene", "flat", "--out", str(out)])
    assert res.exit_code == 1
    assert "g1_29dof" in res.output and "error:" in res.output
    assert _parquets(out) == []


def test_bad_scene_file_is_refused_and_nothing_written(tmp_path, inputs):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[boxes]]\nname = "seat"\ncenter_m = [0, 0, 0.1]\nhalf_size_m = [0.2, 0.2, -0.1]\n')
    out = tmp_path / "out"
    res = runner.invoke(app, ["annotate", str(inputs), "--scene", str(bad), "--out", str(out)])
    assert res.exit_code == 1
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1 and str(bad) in lines[0] and "positive" in lines[0]
    assert not out.exists()


def test_corrupt_file_in_a_batch_is_reported_and_skipped(tmp_path, inputs):
    d = tmp_path / "in"
    d.mkdir()
    (d / "broken.parquet").write_bytes(b"not parquet at all")
    (d / "sit025.parquet").write_bytes((inputs / "sit025.parquet").read_bytes())
    out = tmp_path / "out"
    res = runner.invoke(app, ["annotate", str(d), "--scene", "chair", "--out", str(out)])
    assert res.exit_code == 1
    assert "broken.parquet" in res.output
    assert _parquets(out) == ["sit025.parquet"]


def test_scene_command_show_and_write(tmp_path):
    res = runner.invoke(app, ["scene", "show", "wall:distance_m=0.4,side=right"])
    assert res.exit_code == 0 and "wall" in res.output
    out = tmp_path / "chair.toml"
    res = runner.invoke(app, ["scene", "write", "chair:seat_height_m=0.3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    from wmlabel.scene.io import load_scene

    assert abs(load_scene(str(out)).box("seat").top_height_m() - 0.3) < 1e-9
    assert runner.invoke(app, ["scene", "write", "chair"]).exit_code == 1
