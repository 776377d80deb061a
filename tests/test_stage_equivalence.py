"""`wmlabel run` and the single-stage commands write the same files: byte-identical Parquet (data and
metadata; the stage-history clock is frozen for both) and the same report names, for every stage —
ingest + retarget, smooth, annotate on a given scene, annotate on an inferred scene, scene inference."""

from __future__ import annotations

import datetime as _dt
import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import wmlabel.dataset as wds
from wmlabel.cli import app
from wmlabel.demo import write_demo_inputs
from wmlabel.motion import load_labels
from wmlabel.pipeline import load_pipeline, run_pipeline
from wmlabel.scene.io import load_scene, save_scene

CLIP = "demo_sit_025cm"
FIXED = _dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=_dt.UTC)


class _FrozenClock(_dt.datetime):
    @classmethod
    def now(cls, tz=None):
        return FIXED


def _pipeline(tmp: Path, out: Path, src: Path, scene: str) -> Path:
    p = tmp / f"{out.name}.toml"
    p.write_text(
        f'name = "eq"\noutput = "{out}"\n[inputs]\npaths = ["{src}"]\n[stages.retarget]\nfps = 50\n'
        f'[scenes]\ndefault = "{scene}"\n'
    )
    return p


def _cli(*args) -> None:
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The pipeline (chair scene, then the same output copied and relabelled on an inferred scene) and
    each single-stage command on the same inputs, with the same parameters."""
    tmp = tmp_path_factory.mktemp("eq")
    src = tmp / "src"
    ((npz, scene, _),) = write_demo_inputs(
        [{"task": "sit", "seat_height_m": 0.25, "duration_s": 4.0, "fps": 30.0}], src
    )
    chair = save_scene(scene, tmp / "chair.toml")
    pipe, pipe_infer, cmd = tmp / "pipe", tmp / "pipe_infer", tmp / "cmd"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(wds, "datetime", _FrozenClock)
        first = run_pipeline(load_pipeline(_pipeline(tmp, pipe, src, str(chair))), workers=1, show_progress=False)
        shutil.copytree(pipe, pipe_infer)
        second = run_pipeline(load_pipeline(_pipeline(tmp, pipe_infer, src, "infer")), workers=1, show_progress=False)
        _cli("retarget", src, "--out", cmd / "retarget", "--fps", 50)
        _cli("smooth", pipe / "retarget", "--out", cmd / "smooth")
        _cli("annotate", pipe / "smooth", "--scene", chair, "--out", cmd / "labels")
        _cli("annotate", pipe_infer / "smooth", "--scene", "infer", "--out", cmd / "labels_infer")
        _cli("scene", "infer", pipe_infer / "smooth" / f"{CLIP}.parquet", "--out", cmd / "scene" / f"{CLIP}.toml")
    assert not first.failed and not second.failed, (first.errors, second.errors)
    assert [c.status for c in second.clips] == [{"retarget": "skipped", "smooth": "skipped", "annotate": "done"}]
    return pipe, pipe_infer, cmd


def _same_files(a: Path, b: Path) -> None:
    assert (a / f"{CLIP}.parquet").read_bytes() == (b / f"{CLIP}.parquet").read_bytes()
    assert sorted(p.name for p in (a / "_reports").iterdir()) == sorted(p.name for p in (b / "_reports").iterdir())


def test_retarget_is_the_same_with_its_provenance(runs):
    pipe, _, cmd = runs
    _same_files(pipe / "retarget", cmd / "retarget")
    md = wds.read_metadata(pipe / "retarget" / f"{CLIP}.parquet")
    assert [h["stage"] for h in md["stage_history"]] == ["retarget"]
    assert md["params"]["fps"] == 50.0 and md["params"]["method"] == "dls" and md["params"]["robot"] == "g1_23dof"
    assert sorted(p.name for p in (pipe / "retarget" / "_reports").iterdir()) == [f"{CLIP}.retarget.json"]


def test_smooth_is_the_same(runs):
    pipe, _, cmd = runs
    _same_files(pipe / "smooth", cmd / "smooth")
    md = wds.read_metadata(pipe / "smooth" / f"{CLIP}.parquet")
    assert [h["stage"] for h in md["stage_history"]] == ["retarget", "smooth"]
    assert md["smooth"]["input"]["file"] == str(pipe / "retarget" / f"{CLIP}.parquet")


def test_annotate_is_the_same_with_the_same_summary(runs):
    pipe, _, cmd = runs
    _same_files(pipe / "labels", cmd / "labels")
    names = sorted(p.name for p in (pipe / "labels" / "_reports").iterdir())
    assert names == [f"{CLIP}.annotate.json"]
    a, b = (json.loads((d / "_reports" / names[0]).read_text()) for d in (pipe / "labels", cmd / "labels"))
    assert a.pop("file") != b.pop("file") and a == b
    assert load_labels(pipe / "labels" / f"{CLIP}.parquet").weightless_interval.any()


def test_inferred_scene_is_the_same_in_annotate_run_and_scene_infer(runs):
    _, pipe_infer, cmd = runs
    _same_files(pipe_infer / "labels", cmd / "labels_infer")
    assert sorted(p.name for p in (pipe_infer / "labels" / "_reports").iterdir()) == [
        f"{CLIP}.annotate.json",
        f"{CLIP}.scene_infer.json",
    ]
    from_run = json.loads((pipe_infer / "labels" / "_reports" / f"{CLIP}.scene_infer.json").read_text())
    from_cmd = json.loads((cmd / "scene" / "_reports" / f"{CLIP}.scene_infer.json").read_text())
    assert from_cmd.pop("scene_file").endswith(f"{CLIP}.toml")
    from_cmd["scene"]["source"].pop("input")
    assert from_run == from_cmd
    labelled_on = load_labels(pipe_infer / "labels" / f"{CLIP}.parquet").metadata["scene"]
    written = load_scene(cmd / "scene" / f"{CLIP}.toml")
    assert [b["name"] for b in labelled_on["boxes"]] == [b.name for b in written.boxes] == ["seat"]
    assert written.boxes[0].center_m == pytest.approx(labelled_on["boxes"][0]["center_m"], abs=1e-9)
