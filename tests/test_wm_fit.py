"""Training runs end to end: overfitting a small set, reproducibility, resume, predict, export, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from wmtrain.testing.synthetic import write_synthetic_dataset
from wmtrain.wm.config import WMConfig
from wmtrain.wm.fit import fit, read_metrics

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# a small network for the tests that check plumbing, not learning
TINY = dict(
    hidden_sizes=[32, 32, 16], sequences_per_epoch=8, batch_sequences=4, sequence_frames=40, plot_clips=0, num_threads=1
)


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory, g1):
    d = tmp_path_factory.mktemp("labels")
    write_synthetic_dataset(d, g1, num_clips=4, num_frames=100, seed=1)
    return d


def _weights(run_dir, name="last.pt"):
    return torch.load(run_dir / name, weights_only=True)["model_state"]  # checkpoints are plain data


def test_paper_network_overfits_a_small_labelled_set(tmp_path, g1):
    data = tmp_path / "data"
    write_synthetic_dataset(data, g1, num_clips=2, num_frames=100, seed=0)
    # the paper's network; a larger learning rate and no augmentation so that it can memorise (12 steps)
    cfg = WMConfig(
        epochs=6,
        sequences_per_epoch=8,
        sequence_frames=100,
        batch_sequences=4,
        learning_rate=5e-3,
        dropout=0.0,
        interval_shift_frames=0,
        max_future_offset_frames=0,
        val_fraction=0.0,
        plot_clips=1,
        smoothness_weight=0.01,
        num_threads=1,
    )
    result = fit(data, tmp_path / "run", cfg)
    lines = read_metrics(tmp_path / "run")
    assert len(lines) == 6 and lines[-1]["eval_split"] == "train"
    assert lines[-1]["train_loss"] < lines[0]["train_loss"] / 10
    assert result.best_metrics["interval_iou"] > 0.9
    assert result.best_metrics["f1"] > 0.9
    assert (tmp_path / "run" / "plots").is_dir() and list((tmp_path / "run" / "plots").glob("*.png"))


def test_seeded_runs_are_reproducible(tmp_path, small_dataset):
    cfg = WMConfig(epochs=2, seed=5, **TINY)
    fit(small_dataset, tmp_path / "a", cfg)
    fit(small_dataset, tmp_path / "b", cfg)
    fit(small_dataset, tmp_path / "c", cfg.replace(seed=6))
    wa, wb, wc = (_weights(tmp_path / n) for n in "abc")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    ma, mb = read_metrics(tmp_path / "a"), read_metrics(tmp_path / "b")
    assert [m["train_loss"] for m in ma] == [m["train_loss"] for m in mb]
    split = json.loads((tmp_path / "a" / "split.json").read_text())
    assert len(split["val"]) == 1 and len(split["train"]) == 3 and split["seed"] == 5
    assert "learning_rate = 0.0001" in (tmp_path / "a" / "config.toml").read_text()


def test_resume_continues_exactly(tmp_path, small_dataset):
    from wmlabel.errors import InputError

    cfg = WMConfig(epochs=3, **TINY)
    straight = fit(small_dataset, tmp_path / "straight", cfg)
    first = fit(small_dataset, tmp_path / "resumed", cfg.replace(epochs=2))
    assert first.epochs_done == 2
    # a metrics line written after the last checkpoint (a crash between the two) is dropped
    with open(tmp_path / "resumed" / "metrics.jsonl", "a") as fh:
        fh.write(json.dumps({"epoch": 3, "train_loss": -1}) + "\n")
    again = fit(small_dataset, tmp_path / "resumed", cfg)
    assert again.resumed_from_epoch == 2 and again.epochs_done == 3
    w1, w2 = _weights(tmp_path / "straight"), _weights(tmp_path / "resumed")
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    lines = read_metrics(tmp_path / "resumed")
    assert [m["epoch"] for m in lines] == [1, 2, 3]
    assert lines[2]["train_loss"] == read_metrics(tmp_path / "straight")[2]["train_loss"]
    assert straight.best_epoch >= 1 and (tmp_path / "resumed" / "best.pt").is_file()
    with pytest.raises(InputError, match="learning_rate"):
        fit(small_dataset, tmp_path / "resumed", cfg.replace(learning_rate=1e-3, epochs=4))


def test_resume_warns_about_clips_added_since_the_run_started(tmp_path, g1):
    from wmlabel.log import WeightlessWarning
    from wmlabel.motion import save_labels
    from wmtrain.testing.synthetic import synthetic_sit_labels

    data = tmp_path / "data"
    write_synthetic_dataset(data, g1, num_clips=3, num_frames=60, seed=2)
    cfg = WMConfig(epochs=1, **TINY)
    fit(data, tmp_path / "run", cfg)
    split = json.loads((tmp_path / "run" / "split.json").read_text())
    save_labels(synthetic_sit_labels(g1, "sit_new", num_frames=60, seed=9), data / "sit_new.parquet")
    with pytest.warns(WeightlessWarning, match=r"1 clip\(s\) added to the dataset .* not used when resuming: sit_new"):
        again = fit(data, tmp_path / "run", cfg.replace(epochs=2))
    assert again.resumed_from_epoch == 1
    assert json.loads((tmp_path / "run" / "split.json").read_text())["train"] == split["train"]


def test_predict_writes_prediction_files_on_the_labels_frames(tmp_path, small_dataset, g1):
    from wmlabel import dataset as wds
    from wmlabel.motion import save_labels
    from wmtrain import data as wdata
    from wmtrain.testing.synthetic import synthetic_sit_labels
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.predict import load_prediction, predict_clip, predict_dataset

    run = tmp_path / "run"
    fit(small_dataset, run, WMConfig(epochs=1, **TINY))
    data = tmp_path / "data"
    for f in small_dataset.glob("*.parquet"):
        (data / f.name).parent.mkdir(exist_ok=True)
        (data / f.name).write_bytes(f.read_bytes())
    save_labels(synthetic_sit_labels(g1, "fast", num_frames=240, fps=120.0), data / "fast.parquet")
    pred = tmp_path / "pred"
    written, errors = predict_dataset(run / "best.pt", data, pred)
    assert errors == [] and len(written) == 5
    w, md = load_prediction(pred / "fast.wm_pred.parquet")
    table, _ = wds.read_table(pred / "fast.wm_pred.parquet")
    assert md["schema"] == "wm_prediction" and md["fps"] == 120.0 and md["clip_id"] == "fast"
    assert w.shape == (240, 23) and table.column("frame").to_pylist() == list(range(240))
    assert md["stage_history"][-1]["stage"] == "wm_predict" and md["wm_prediction"]["checkpoint_sha256"]
    # the 50 Hz prediction, interpolated back onto the 120 fps frames
    bundle = load_bundle(run / "best.pt")
    clip = [c for c in wdata.load_dataset(data).clips if c.clip_id == "fast"][0]
    np.testing.assert_allclose(w, predict_clip(bundle, clip), atol=1e-6)


def test_predict_never_writes_into_the_labels_folder(tmp_path, small_dataset):
    import pyarrow.dataset as pads
    from typer.testing import CliRunner

    from wmtrain.cli import app

    run = tmp_path / "run"
    fit(small_dataset, run, WMConfig(epochs=1, **TINY))
    before = {p.name for p in small_dataset.rglob("*")}
    cli = CliRunner()
    for out in (small_dataset, small_dataset / "pred"):
        r = cli.invoke(app, ["predict", str(run / "best.pt"), str(small_dataset), "--out", str(out)])
        assert r.exit_code == 1 and "must not be the labels folder" in r.output, r.output
        assert r.output.count("\n") == 1 and r.output.startswith(f"error: {out}: ")
    assert {p.name for p in small_dataset.rglob("*")} == before
    r = cli.invoke(app, ["predict", str(run / "best.pt"), str(small_dataset), "--out", str(tmp_path / "pred")])
    assert r.exit_code == 0, r.output
    # the labels folder still reads as one labels table: every row a labels row, no nulls from other schemas
    table = pads.dataset(str(small_dataset), format="parquet").to_table()
    assert table.num_rows == 4 * 100 and table.column("wm_target").null_count == 0
    assert "wm_pred" not in table.column_names


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        (["--set", "learning_rate=abc"], "learning_rate must be a number, got 'abc'"),
        (["--set", "learning_rate=nan"], "learning_rate must be finite, got nan"),
        (["--set", 'hidden_sizes="x"'], "hidden_sizes must be a list of integers, got 'x'"),
        (["--set", "hidden_sizes=[32, 0]"], "hidden_sizes must be positive"),
        (["--epochs", "0"], "epochs must be at least 1, got 0"),
        (["--set", "epochs=0"], "epochs must be at least 1, got 0"),
        (["--set", "learning_rte=1e-3"], "unknown key 'learning_rte' in [WM config]"),
    ],
)
def test_fit_refuses_bad_settings_in_one_line(tmp_path, small_dataset, setting, message):
    from typer.testing import CliRunner

    from wmtrain.cli import app

    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["fit", str(small_dataset), "--out", str(run), *setting])
    assert r.exit_code == 1 and message in r.output, r.output
    assert r.output.count("\n") == 1 and r.output.startswith("error: ") and "Traceback" not in r.output
    assert not run.exists()


@pytest.mark.parametrize("fmt", ["torchscript", "onnx"])
def test_export_equals_pytorch(tmp_path, small_dataset, fmt):
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.export import export_model

    run = tmp_path / "run"
    fit(small_dataset, run, WMConfig(epochs=1, **TINY))
    out = export_model(run / "best.pt", fmt, tmp_path / ("wm.pt" if fmt == "torchscript" else "wm.onnx"))
    meta = json.loads(out.with_suffix(out.suffix + ".json").read_text())
    assert meta["input_dim"] == 230 and len(meta["joint_names"]) == 23
    bundle = load_bundle(run / "best.pt")
    torch.manual_seed(0)
    x = torch.randn(3, 13, 230) * 0.5
    h0, c0 = bundle.model.initial_state(3)
    h0 = h0 + 0.1  # a non-zero state, as when stepping
    with torch.no_grad():
        w, (h1, c1) = bundle.model(x, (h0, c0))
    if fmt == "torchscript":
        ts = torch.jit.load(str(out))
        with torch.no_grad():
            got = [t.numpy() for t in ts(x, h0, c0)]
            x1 = torch.randn(1, 1, 230)  # another batch and sequence length than traced
            np.testing.assert_allclose(
                ts(x1, *bundle.model.initial_state(1))[0].numpy(), bundle.model(x1)[0].numpy(), atol=1e-6
            )
    else:
        import onnxruntime as ort

        sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
        got = sess.run(None, {"x": x.numpy(), "h0": h0.numpy(), "c0": c0.numpy()})
        assert (
            json.loads({p.key: p.value for p in __import__("onnx").load(str(out)).metadata_props}["wmtrain"])["robot"]
            == "g1_23dof"
        )
    for a, b in zip(got, (w, h1, c1)):
        np.testing.assert_allclose(a, b.numpy(), atol=1e-5)


def test_cli_fit_predict_export(tmp_path, small_dataset):
    from typer.testing import CliRunner

    from wmtrain.cli import app

    runner = CliRunner()
    cfg = tmp_path / "wm.toml"
    cfg.write_text(
        "hidden_sizes = [32, 32, 16]\nsequences_per_epoch = 8\nbatch_sequences = 4\nsequence_frames = 40\n"
        "plot_clips = 1\nnum_threads = 1\n"
    )
    run = tmp_path / "run"
    r = runner.invoke(
        app,
        [
            "fit",
            str(small_dataset),
            "--out",
            str(run),
            "--config",
            str(cfg),
            "--epochs",
            "1",
            "--seed",
            "3",
            "--set",
            "learning_rate=2e-4",
        ],
    )
    assert r.exit_code == 0, r.output
    resolved = (run / "config.toml").read_text()
    assert "learning_rate = 0.0002" in resolved and "seed = 3" in resolved and "epochs = 1" in resolved
    assert {p.name for p in run.iterdir()} >= {
        "config.toml",
        "split.json",
        "metrics.jsonl",
        "best.pt",
        "last.pt",
        "plots",
    }
    # resume with more epochs and no --config: the run's own config is used
    r = runner.invoke(app, ["fit", str(small_dataset), "--out", str(run), "--epochs", "2"])
    assert r.exit_code == 0, r.output
    assert [m["epoch"] for m in read_metrics(run)] == [1, 2]
    r = runner.invoke(app, ["fit", str(small_dataset), "--out", str(run), "--epochs", "3", "--set", "dropout=0.3"])
    assert r.exit_code == 1 and "dropout" in r.output
    pred = tmp_path / "pred"
    r = runner.invoke(app, ["predict", str(run / "best.pt"), str(small_dataset), "--out", str(pred), "--plot"])
    assert r.exit_code == 0, r.output
    assert len(list(pred.glob("*.wm_pred.parquet"))) == 4 and len(list((pred / "_reports").glob("*.png"))) == 4
    r = runner.invoke(app, ["export", str(run / "best.pt"), "--format", "onnx"])
    assert r.exit_code == 0 and (run / "best.onnx").is_file()
    r = runner.invoke(app, ["export", str(run / "best.pt"), "--format", "tflite"])
    assert r.exit_code == 1 and "tflite" in r.output
    r = runner.invoke(app, ["fit", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r2")])
    assert r.exit_code == 1 and "nowhere" in r.output


def test_named_validation_clips(tmp_path, small_dataset):
    from wmlabel.errors import InputError

    fit(small_dataset, tmp_path / "r", WMConfig(epochs=0, val_clips=["sit_002"], **TINY))
    split = json.loads((tmp_path / "r" / "split.json").read_text())
    assert split["val"] == ["sit_002"] and split["train"] == ["sit_000", "sit_001", "sit_003"]
    with pytest.raises(InputError, match="sit_009"):
        fit(small_dataset, tmp_path / "r2", WMConfig(epochs=0, val_clips=["sit_009"], **TINY))
