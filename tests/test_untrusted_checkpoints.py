"""Checkpoints from elsewhere never run code: a crafted pickle payload is refused in one line, the payload never runs.

Each crafted file holds an object whose unpickling would create a marker file (the test first proves the payload
is live by unpickling one copy the unsafe way); every wmtrain path that reads a checkpoint must refuse it:
``predict`` / ``export`` / ``fit`` (resume) for WM checkpoints, ``finetune`` (stage-1 policy and ``--wm``),
``play`` and ``ppo --resume`` for policy checkpoints.
"""

from __future__ import annotations

import pickle
import shutil

import pytest
import torch
from test_env import save_standing_labels
from typer.testing import CliRunner

from wmtrain.cli import app
from wmtrain.rl.checkpoints import checkpoints
from wmtrain.wm.checkpoint import FORMAT, save_checkpoint
from wmtrain.wm.config import WMConfig
from wmtrain.wm.model import build_model

pytestmark = pytest.mark.usefixtures("one_torch_thread")


class _Payload:
    """Unpickling this runs ``exec``, which creates ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').close()",))


def _craft(path, marker, style: str, extra: dict | None = None):
    """A checkpoint-looking file carrying the payload: torch's zip format or a bare pickle renamed ``.pt``."""
    doc = {
        "format": FORMAT,
        "actor_state_dict": _Payload(marker),
        "model_state": _Payload(marker),
        "iter": 0,
        **(extra or {}),
    }
    if style == "torch":
        torch.save(doc, path)
    else:
        path.write_bytes(pickle.dumps(doc))
    return path


def _assert_refused(res, marker, path):
    assert res.exit_code == 1, res.output
    assert not marker.exists(), "the payload ran"
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {path}: "), res.output
    # what the reader met: the pickled callable (torch's zip format) or a bare pickle
    assert "'exec', not only tensors; refused unrun" in errors[0] or "pickles are never loaded" in errors[0]
    assert "Traceback" not in res.output


@pytest.mark.parametrize("style", ["torch", "pickle"])
def test_the_payload_is_live(tmp_path, style):
    marker = tmp_path / "ran"
    f = _craft(tmp_path / "x.pt", marker, style)
    if style == "torch":
        torch.load(f, weights_only=False)
    else:
        pickle.loads(f.read_bytes())
    assert marker.exists()  # so the refusals below are meaningful


def _tiny_wm(g1, path):
    cfg = WMConfig(hidden_sizes=[8, 8], lstm_layers=1)
    torch.manual_seed(0)
    save_checkpoint(
        path,
        {
            "config": cfg.to_dict(),
            "model_state": build_model(cfg, g1.num_dof).state_dict(),
            "optimizer_state": None,
            "epoch": 0,
            "robot": g1.name,
            "joint_names": list(g1.joint_names),
            "timestep_hz": 50.0,
            "split": {"train": [], "val": []},
            "best": {},
            "version": "0",
        },
    )
    return path


@pytest.fixture(scope="module")
def stage1(g1, tmp_path_factory):
    """A one-iteration stage-1 run on a standing clip, and a tiny valid WM checkpoint."""
    d = tmp_path_factory.mktemp("stage1")
    labels = d / "labels"
    save_standing_labels(g1, labels, num_frames=20)
    run = d / "run"
    res = CliRunner().invoke(
        app, ["ppo", str(labels), "--clip", "stand", "--out", str(run), "--num-envs", "2", "--iterations", "1"]
    )
    assert res.exit_code == 0, res.output
    return labels, run, _tiny_wm(g1, d / "wm.pt")


@pytest.mark.parametrize("style", ["torch", "pickle"])
def test_wm_checkpoint_payload_is_refused_by_predict_export_and_fit(tmp_path, stage1, style):
    labels, _, _ = stage1
    marker = tmp_path / "ran"
    bad = _craft(tmp_path / "best.pt", marker, style)
    cli = CliRunner()
    _assert_refused(cli.invoke(app, ["predict", str(bad), str(labels), "--out", str(tmp_path / "pred")]), marker, bad)
    _assert_refused(cli.invoke(app, ["export", str(bad), "--format", "torchscript"]), marker, bad)
    run = tmp_path / "fitrun"
    run.mkdir()
    last = _craft(run / "last.pt", marker, style)
    _assert_refused(cli.invoke(app, ["fit", str(labels), "--out", str(run), "--epochs", "1"]), marker, last)


def test_finetune_refuses_a_crafted_stage1_checkpoint_and_a_crafted_wm(tmp_path, stage1):
    _, run, wm = stage1
    marker = tmp_path / "ran"
    cli = CliRunner()
    bad_wm = _craft(tmp_path / "wm.pt", marker, "torch")
    res = cli.invoke(
        app,
        [
            "finetune",
            str(run),
            "--wm",
            str(bad_wm),
            "--out",
            str(tmp_path / "ft1"),
            "--iterations",
            "1",
            "--num-envs",
            "2",
        ],
    )
    _assert_refused(res, marker, bad_wm)
    assert not (tmp_path / "ft1").exists()  # refused before anything was written
    s1 = tmp_path / "s1"
    shutil.copytree(run, s1)
    bad = _craft(checkpoints(s1)[-1], marker, "torch")
    res = cli.invoke(
        app,
        ["finetune", str(s1), "--wm", str(wm), "--out", str(tmp_path / "ft2"), "--iterations", "1", "--num-envs", "2"],
    )
    _assert_refused(res, marker, bad)
    assert not (tmp_path / "ft2").exists()


def test_play_and_resume_refuse_a_crafted_policy_checkpoint(tmp_path, stage1):
    labels, run, _ = stage1
    marker = tmp_path / "ran"
    r = tmp_path / "run"
    shutil.copytree(run, r)
    bad = _craft(checkpoints(r)[-1], marker, "pickle")
    cli = CliRunner()
    _assert_refused(cli.invoke(app, ["play", str(r), "--save", str(tmp_path / "p.rrd"), "--steps", "2"]), marker, bad)
    res = cli.invoke(
        app,
        ["ppo", str(labels), "--clip", "stand", "--out", str(r), "--iterations", "1", "--resume", "--num-envs", "2"],
    )
    _assert_refused(res, marker, bad)
