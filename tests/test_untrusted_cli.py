"""Every wmlabel / wmtrain command answers bad input as a user meets it: one ``error:`` line naming the file and the
problem, a non-zero exit, no traceback, and a bad file in a batch never stops the good ones."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from conftest import REPO, standing_motion
from test_env import save_standing_labels
from test_untrusted_checkpoints import _tiny_wm, stage1  # noqa: F401  (the module fixture of a one-iteration run)
from typer.testing import CliRunner

from wmlabel.cli import app as label_app
from wmlabel.motion import save_robot_motion
from wmtrain.cli import app as train_app

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _run(app, *args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_error(res, path, needle: str) -> str:
    """The command failed with exactly one ``error:`` line naming ``path`` and ``needle``, and no traceback."""
    assert res.exit_code != 0, res.output
    assert "Traceback" not in res.output
    assert not isinstance(res.exception, Exception) or isinstance(res.exception, SystemExit), res.exception
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, res.output
    assert str(path) in errors[0] and needle in errors[0], errors[0]
    return errors[0]


@pytest.fixture(scope="module")
def labels(g1, tmp_path_factory):
    d = tmp_path_factory.mktemp("labels")
    save_standing_labels(g1, d, num_frames=60, clip_id="stand")
    save_standing_labels(g1, d, num_frames=60, clip_id="stand2")
    return d


@pytest.fixture(scope="module")
def wm(g1, tmp_path_factory):
    return _tiny_wm(g1, tmp_path_factory.mktemp("wm") / "wm.pt")


def _bad_metadata_copy(src: Path, dst: Path) -> Path:
    t = pq.read_table(src)
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, b"weightless": b"{not json"}), dst)
    return dst


@pytest.fixture
def afile(tmp_path) -> Path:
    f = tmp_path / "afile.txt"
    f.write_text("notes\n")
    return f


# ---------------------------------------------------------------------------- --out naming a file


def test_out_naming_a_file_is_one_line_for_every_command(tmp_path, afile, labels, wm):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"labels": str(labels), "clip_id": "stand", "env": {}}))
    in_the_way = "cannot write (a file is in the way: not a folder)"
    cases = [
        (train_app, ["fit", labels, "--out", afile, "--epochs", "1"]),
        (train_app, ["predict", wm, labels, "--out", afile]),
        (train_app, ["ppo", labels, "--clip", "stand", "--out", afile, "--iterations", "1"]),
        (train_app, ["finetune", run, "--wm", wm, "--out", afile, "--iterations", "1"]),
        (train_app, ["eval", run, "--task", "sit", "--out", afile, "--trials", "1"]),
        (train_app, ["play", run, "--save", afile / "x.rrd"]),
        (train_app, ["export", wm, "--format", "onnx", "--out", afile / "x.onnx"]),
        (label_app, ["export", labels, "--format", "csv", "--out", afile]),
        (label_app, ["export", labels / "stand.parquet", "--format", "mjlab-npz", "--out", afile / "a.npz"]),
    ]
    for app, args in cases:
        _one_error(_run(app, *args), f"error: {afile}: ", in_the_way)
    assert afile.read_text() == "notes\n"


def test_export_torchscript_refuses_a_text_file_name(tmp_path, afile, wm):
    _one_error(_run(train_app, "export", wm, "--format", "torchscript", "--out", afile), afile,
               "--out must name a .pt or .pth file for --format torchscript")
    assert afile.read_text() == "notes\n"


def test_export_and_import_refuse_out_equal_to_the_input(tmp_path, labels):
    _one_error(_run(label_app, "export", labels, "--format", "csv", "--out", labels), labels,
               "--out is the input folder")
    assert not list(labels.glob("*.csv"))
    csvs = tmp_path / "csvs"
    assert _run(label_app, "export", labels, "--format", "csv", "--out", csvs).exit_code == 0
    _one_error(_run(label_app, "import", csvs, "--format", "csv", "--out", csvs), csvs, "--out is the input folder")
    assert not list(csvs.glob("*.parquet"))
    afile = tmp_path / "afile.txt"
    afile.write_text("notes\n")
    _one_error(_run(label_app, "import", csvs, "--format", "csv", "--out", afile), f"error: {afile}: ",
               "cannot write (a file is in the way: not a folder)")


# ---------------------------------------------------------------------------- metadata that is not JSON


def test_bad_metadata_json_is_one_line_and_the_batch_goes_on(tmp_path, labels):
    d = tmp_path / "ds"
    shutil.copytree(labels, d)
    bad = _bad_metadata_copy(labels / "stand.parquet", d / "a_bad.parquet")
    needle = "weightless metadata is not valid JSON"
    res = _run(label_app, "validate", d)
    _one_error(res, bad, needle)
    assert res.output.count("ok  ") == 2  # the files after the bad one were checked
    _one_error(_run(label_app, "info", bad), bad, needle)
    res = _run(label_app, "export", d, "--format", "csv", "--out", tmp_path / "csv")
    assert _one_error(res, bad, needle).startswith(f"error: {bad}: ")  # the input is named, not the output
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["stand.csv", "stand2.csv"]
    res = _run(label_app, "smooth", bad, "--out", tmp_path / "sm")
    assert "decoder.py" not in _one_error(res, bad, needle)


def test_wmtrain_fit_and_predict_skip_a_bad_file_and_exit_non_zero(tmp_path, labels, wm):
    d = tmp_path / "ds"
    shutil.copytree(labels, d)
    bad = _bad_metadata_copy(labels / "stand.parquet", d / "a_bad.parquet")
    res = _run(train_app, "predict", wm, d, "--out", tmp_path / "pred")
    _one_error(res, bad, "weightless metadata is not valid JSON")
    assert sorted(p.name for p in (tmp_path / "pred").glob("*.parquet")) == [
        "stand.wm_pred.parquet", "stand2.wm_pred.parquet"]
    run = tmp_path / "fit"
    res = _run(train_app, "fit", d, "--out", run, "--epochs", "1", "--set", "hidden_sizes=[8, 8]",
               "--set", "lstm_layers=1", "--set", "sequences_per_epoch=2", "--set", "batch_sequences=2",
               "--set", "sequence_frames=20", "--set", "plot_clips=0", "--set", "num_threads=1")
    _one_error(res, bad, "weightless metadata is not valid JSON")
    assert (run / "last.pt").is_file() and json.loads((run / "data_errors.json").read_text())[0].startswith(str(bad))


# ---------------------------------------------------------------------------- checkpoints


def test_wm_checkpoint_without_config_or_with_wrong_shapes(tmp_path, labels, wm):
    ck = torch.load(wm, weights_only=True)
    no_config = tmp_path / "no_config.pt"
    torch.save({k: v for k, v in ck.items() if k != "config"}, no_config)
    _one_error(_run(train_app, "predict", no_config, labels, "--out", tmp_path / "p1"), no_config,
               "WM checkpoint has no 'config'")
    shapes = tmp_path / "shapes.pt"
    torch.save({**ck, "model_state": {k: torch.zeros(v.shape[0] + 1, *v.shape[1:]) if v.ndim else v
                                      for k, v in ck["model_state"].items()}}, shapes)
    line = _one_error(_run(train_app, "predict", shapes, labels, "--out", tmp_path / "p2"), shapes,
                      "model_state does not fit the network: tensor 'q_mean' has shape (24,), the network needs (23,)")
    assert "checkpoint made for robot 'g1_23dof' with 23 joints" in line
    assert not (tmp_path / "p1").exists() and not (tmp_path / "p2").exists()


def test_policy_checkpoint_of_wrong_shapes_and_run_json_without_clip_id(tmp_path, stage1):  # noqa: F811
    _, run, _ = stage1
    r = tmp_path / "run"
    shutil.copytree(run, r)
    (ck_path,) = r.glob("model_*.pt")
    ck = torch.load(ck_path, weights_only=True)
    ck["actor_state_dict"]["mlp.0.weight"] = torch.zeros(3, 3)
    torch.save(ck, ck_path)
    _one_error(_run(train_app, "play", r, "--save", tmp_path / "p.rrd", "--steps", "2"), ck_path,
               "actor_state_dict does not fit the network: tensor 'mlp.0.weight' has shape (3, 3)")
    r2 = tmp_path / "run2"
    shutil.copytree(run, r2)
    doc = json.loads((r2 / "run.json").read_text())
    del doc["clip_id"]
    (r2 / "run.json").write_text(json.dumps(doc))
    _one_error(_run(train_app, "play", r2, "--save", tmp_path / "p.rrd", "--steps", "2"), r2 / "run.json",
               "has no 'clip_id'")
    assert not (tmp_path / "p.rrd").exists()


class _OsPayload:
    """Unpickling this calls ``os.mkdir`` (``posix.mkdir``: a module torch blocks outright)."""

    def __init__(self, target):
        self.target = str(target)

    def __reduce__(self):
        return (os.mkdir, (self.target,))


def test_torch_payload_in_a_blocked_module_is_named(tmp_path, labels):
    marker = tmp_path / "ran"
    bad = tmp_path / "best.pt"
    torch.save({"format": "wmtrain.wm/1", "model_state": _OsPayload(marker)}, bad)
    torch.load(bad, weights_only=False)  # the payload is live
    assert marker.is_dir()
    marker.rmdir()
    line = _one_error(_run(train_app, "predict", bad, labels, "--out", tmp_path / "p"), bad,
                      f"holds a Python object of type '{os.mkdir.__module__}.mkdir', not only tensors; refused unrun")
    assert "PyTorch 2.6" not in line and not marker.exists()


# ---------------------------------------------------------------------------- options and odd values


def _amass(path, T=8, **over):
    fields = {"poses": np.zeros((T, 156)), "trans": np.tile([0.0, 0.0, 0.9], (T, 1)), "betas": np.zeros(16),
              "gender": np.array("female"), "mocap_framerate": np.array(60.0)}
    np.savez(path, **{**fields, **over})
    return path


def test_fps_inf_is_refused_up_front(tmp_path):
    src = _amass(tmp_path / "a.npz")
    res = _run(label_app, "retarget", src, "--fps", "inf", "--out", tmp_path / "out")
    assert res.exit_code == 1 and res.output.strip() == "error: --fps must be a frame rate above 0 and at most " \
        "1000 Hz, got inf"
    assert not (tmp_path / "out").exists()


def test_a_translation_of_1e30_is_named_and_the_good_file_retargeted(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    _amass(d / "good.npz")
    trans = np.tile([0.0, 0.0, 0.9], (8, 1))
    trans[3, 0] = 1e30
    bad = _amass(d / "huge.npz", trans=trans)
    res = _run(label_app, "retarget", d, "--out", tmp_path / "out")
    _one_error(res, bad, "joint_pos_m reaches 1e+30 m from the origin (first at frame 3)")
    assert (tmp_path / "out" / "good.parquet").is_file()


def test_ragged_csv_row_and_two_rate_npz_are_named(tmp_path, labels):
    exported = tmp_path / "exp"
    assert _run(label_app, "export", labels, "--format", "csv", "--out", exported).exit_code == 0
    d = tmp_path / "in"
    d.mkdir()
    shutil.copy(exported / "stand.csv", d / "good.csv")
    lines = (exported / "stand.csv").read_text().splitlines()
    width = len(lines[0].split(","))
    lines[5] = ",".join(lines[5].split(",")[:-3])
    (d / "ragged.csv").write_text("\n".join(lines) + "\n")
    res = _run(label_app, "import", d, "--format", "csv", "--out", tmp_path / "imp")
    line = _one_error(res, d / "ragged.csv", f"row 6 has {width - 3} columns, the header {width}")
    assert "usecols" not in line and (tmp_path / "imp" / "good.parquet").is_file()
    npz = tmp_path / "npz"
    assert _run(label_app, "export", labels, "--format", "mjlab-npz", "--out", npz).exit_code == 0
    fields = dict(np.load(npz / "stand.npz"))
    np.savez(npz / "stand.npz", **{**fields, "fps": np.array([[50.0, 60.0]])})
    res = _run(label_app, "import", npz, "--format", "mjlab-npz", "--out", tmp_path / "imp2")
    _one_error(res, npz / "stand.npz", "field 'fps' must be one frame rate, got 2 values [50.0, 60.0]")
    assert (tmp_path / "imp2" / "stand2.parquet").is_file()


def test_epochs_minus_one_names_its_bound(tmp_path, labels):
    res = _run(train_app, "fit", labels, "--out", tmp_path / "run", "--epochs", "-1")
    assert res.exit_code == 1 and res.output.strip() == "error: --epochs must be at least 1, got -1"
    res = _run(train_app, "fit", labels, "--out", tmp_path / "run", "--set", "batch_sequences=0")
    assert "batch_sequences must be >= 1, got 0" in res.output and "epochs" not in res.output
    assert not (tmp_path / "run").exists()


_BVH = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS {channels}
  End Site
  {{
    OFFSET 0 10 0
  }}
}}
MOTION
Frames: {frames}
Frame Time: 0.01
{data}
"""


def test_bvh_frames_header_is_checked_against_the_data(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    ch = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    short = d / "short.bvh"
    short.write_text(_BVH.format(channels=ch, frames=50, data="\n".join(["0 90 0 0 0 0"] * 100)))
    empty = d / "empty.bvh"
    empty.write_text(_BVH.format(channels="0", frames=100_000_000, data=""))
    res = _run(label_app, "ingest", short, "--out", tmp_path / "o1")
    _one_error(res, short, "BVH header says Frames: 50 but the data holds 100 frames of 6 channels")
    res = _run(label_app, "ingest", empty, "--out", tmp_path / "o2")
    _one_error(res, empty, "BVH skeleton has no CHANNELS")


# ---------------------------------------------------------------------------- pipeline files


@pytest.mark.parametrize(
    "text, needle",
    [
        ('name = 3\n[inputs]\npaths = ["in"]\n', "[top level] name must be a string, got int 3"),
        ('output = ["a"]\n[inputs]\npaths = ["in"]\n', "[top level] output must be a string, got list ['a']"),
        ('[inputs]\npaths = ["in"]\nbody_model_dir = "no_models"\n', "inputs.body_model_dir 'no_models' is not a"),
        ('[inputs]\npaths = ["in"]\n[[scenes.rules]]\nmatch = "*"\nscene = "sofa"\n',
         "scenes.rules[0] scene 'sofa': scene spec 'sofa' is neither a preset"),
    ],
)
def test_pipeline_file_mistakes_are_found_at_load(tmp_path, text, needle, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in").mkdir()
    _amass(tmp_path / "in" / "a.npz")
    (tmp_path / "p.toml").write_text(text)
    _one_error(_run(label_app, "run", "p.toml", "--out", "out"), "p.toml", needle)
    assert not (tmp_path / "out").exists() and not (tmp_path / "['a']").exists()


def test_pkl_files_are_not_inputs_and_a_refused_run_leaves_no_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "x.pkl").write_bytes(b"\x80\x04N.")
    (tmp_path / "p.toml").write_text('[inputs]\npaths = ["in"]\n')
    _one_error(_run(label_app, "run", "p.toml", "--out", "out"), "p.toml", "the inputs match no motion file")
    assert not (tmp_path / "out").exists()


def test_a_killed_worker_is_reported_and_the_rest_goes_on():
    from pool_tasks import die_on_bad

    from wmlabel.pipeline.executors import WORKER_DIED, LocalExecutor

    got = []
    tasks = ["a", "b", "bad", "c", "d"]
    LocalExecutor(workers=2).map(die_on_bad, tasks, got.append, show_progress=False,
                                 on_crash=lambda t, why: f"crashed {t}: {why}")
    assert sorted(got) == ["a", "b", "c", f"crashed bad: {WORKER_DIED}", "d"]


# ---------------------------------------------------------------------------- validate and smooth


def _write_with(path, motion, **columns):
    t = motion.to_table()
    for name, values in columns.items():
        t = t.set_column(t.schema.get_field_index(name), t.schema.field(name), values)
    pq.write_table(t, path)
    return path


def test_validate_flags_nan_joint_angles_and_backward_time(g1, tmp_path):
    m = standing_motion(g1, 10)
    good = save_robot_motion(m, tmp_path / "good.parquet")
    dof = m.dof_pos_rad.copy()
    dof[4, 2] = np.nan
    from wmlabel.motion import fixed_list_array

    nan = _write_with(tmp_path / "nan.parquet", m, dof_pos_rad=fixed_list_array(dof))
    t = m.time_s.copy()
    t[5] = 0.01
    back = _write_with(tmp_path / "back.parquet", m, time_s=pa.array(t))
    res = _run(label_app, "validate", tmp_path)
    assert res.exit_code == 1 and f"ok  {good}" in res.output
    errs = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errs) == 2
    assert f"error: {nan}: column 'dof_pos_rad' has 1 non-finite value(s) (NaN or infinity)" in errs
    assert any(ln.startswith(f"error: {back}: column 'time_s' is not strictly increasing (row 5") for ln in errs)
    res = _run(label_app, "smooth", back, "--out", tmp_path / "sm")
    _one_error(res, back, "column 'time_s' is not strictly increasing")


# ---------------------------------------------------------------------------- what a user reads


def test_the_onnx_exporters_torchvision_notes_are_dropped_and_nothing_else(caplog):
    import logging

    from wmlabel.log import ONNX_TORCHVISION_NOTES, drop_log_records

    logger = logging.getLogger(ONNX_TORCHVISION_NOTES[0])
    with caplog.at_level(logging.WARNING, logger=ONNX_TORCHVISION_NOTES[0]), drop_log_records(*ONNX_TORCHVISION_NOTES):
        logger.warning("torchvision is not installed. Skipping %s", "torchvision::nms")
        logger.warning("an exporter problem of our network")
    logger.warning("torchvision is not installed. Skipping %s", "torchvision::roi_align")  # outside: kept
    assert [r.getMessage() for r in caplog.records] == [
        "an exporter problem of our network", "torchvision is not installed. Skipping torchvision::roi_align"]


def test_ppo_help_for_aids_matches_the_default():
    from wmtrain.env.config import AIDS_ASSIST

    text = " ".join(_run(train_app, "ppo", "--help").output.split())
    assert ("root assistance" in text) == AIDS_ASSIST


def test_docs_and_docstrings_name_no_machine_paths():
    files = [*REPO.glob("docs/*.md"), *REPO.glob("bench/*.py"), *REPO.glob("wmlabel/**/*.py"),
             *REPO.glob("wmtrain/**/*.py"), REPO / "README.md"]
    found = [f"{f.relative_to(REPO)}: {m.group(0)}" for f in files if f.is_file()
             for m in re.finditer(r"(?<![\w.])/(?:work|tmp)/[\w./-]*", f.read_text(errors="replace"))]
    assert not found, found


def test_human_metadata_of_the_wrong_types_is_named_by_every_reader(tmp_path):
    src = _amass(tmp_path / "walk.npz")
    assert _run(label_app, "ingest", src, "--out", tmp_path / "hm").exit_code == 0
    good = tmp_path / "hm" / "walk.parquet"
    t = pq.read_table(good)
    md = json.loads(t.schema.metadata[b"weightless"])
    d = tmp_path / "odd"
    d.mkdir()
    for name, change in (("parents", {"joint_parents": [99] * len(md["joint_parents"])}),
                         ("height", {"subject_height_m": "tall"}), ("clip", {"clip_id": 5})):
        raw = json.dumps({**md, **change}).encode()
        pq.write_table(t.replace_schema_metadata({**t.schema.metadata, b"weightless": raw}), d / f"{name}.parquet")
    res = _run(label_app, "retarget", d / "parents.parquet", "--out", tmp_path / "rt")
    _one_error(res, d / "parents.parquet", "metadata joint_parents must give each of the 24 joints a parent index")
    res = _run(label_app, "validate", d)
    errs = sorted(ln for ln in res.output.splitlines() if ln.startswith("error:"))
    assert res.exit_code == 1 and len(errs) == 3 and "Traceback" not in res.output
    assert "metadata clip_id must be a non-empty string, got 5" in errs[0]
    assert "metadata subject_height_m must be a stature in metres, got 'tall'" in errs[1]


def test_an_infinite_option_is_refused_before_training(tmp_path, labels):
    res = _run(train_app, "ppo", labels, "--clip", "stand", "--out", tmp_path / "run", "--ankle-feedback", "inf",
               "--iterations", "1", "--num-envs", "1")
    assert res.exit_code == 1 and res.output.strip() == (
        "error: env config: ankle_tilt_feedback must be a finite number, got inf")
    assert not (tmp_path / "run").exists()


def test_export_names_the_bad_input_not_its_output_and_plot_refuses_an_empty_clip(g1, tmp_path):
    d = tmp_path / "ds"
    save_robot_motion(standing_motion(g1, 5, 50.0, "one"), d / "one.parquet")
    empty = save_robot_motion(standing_motion(g1, 0, 50.0, "zero"), d / "zero.parquet")
    res = _run(label_app, "export", d, "--format", "csv", "--out", tmp_path / "csv")
    line = _one_error(res, empty, "clip 'zero' has no frames; at least 1 needed; nothing exported")
    assert line.startswith(f"error: {empty}: ") and "zero.csv" not in line
    assert [p.name for p in (tmp_path / "csv").iterdir()] == ["one.csv"]
    _one_error(_run(label_app, "validate", d), empty, "has no frames (0 rows)")
    _one_error(_run(label_app, "plot", empty, "--out", tmp_path / "z.png"), empty, "has no frames: nothing to plot")


def test_a_missing_input_is_refused_before_any_folder_is_made(tmp_path):
    for command in ("ingest", "retarget"):
        res = _run(label_app, command, tmp_path / "no_such.npz", "--out", tmp_path / command)
        _one_error(res, tmp_path / "no_such.npz", "no such file or directory")
        assert not (tmp_path / command).exists()


def test_a_folder_given_as_checkpoint_and_a_dataset_of_one_bad_file_say_so(tmp_path, labels):
    _one_error(_run(train_app, "export", labels, "--format", "onnx"), labels, "is a folder, not a WM checkpoint")
    bad = _bad_metadata_copy(labels / "stand.parquet", tmp_path / "bad.parquet")
    res = _run(train_app, "fit", bad, "--out", tmp_path / "run", "--epochs", "1")
    _one_error(res, bad, "no usable labels clips (1 unreadable, the first: ")
    assert "weightless metadata is not valid JSON" in res.output and not (tmp_path / "run").exists()
