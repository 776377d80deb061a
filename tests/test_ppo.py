"""Stage-1 PPO: runner config, a two-iteration training run end to end, resume, export, play."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_env import save_standing_labels
from typer.testing import CliRunner

from wmtrain.cli import app
from wmtrain.rl.checkpoints import checkpoints
from wmtrain.rl.config import PPOConfig, runner_config


def test_runner_config_is_asymmetric_and_takes_the_wm_group():
    cfg = runner_config(PPOConfig())
    assert cfg["obs_groups"] == {"actor": ["actor"], "critic": ["actor", "privileged"]}
    assert cfg["actor"]["distribution_cfg"]["class_name"].endswith("rsl_adapter:CorrelatedGaussian")
    assert runner_config(PPOConfig(noise_correlation=0.0))["actor"]["distribution_cfg"]["class_name"] == (
        "GaussianDistribution"
    )
    assert "distribution_cfg" not in cfg["critic"]
    cfg2 = runner_config(PPOConfig(), ("wm",))
    assert cfg2["obs_groups"] == {"actor": ["actor", "wm"], "critic": ["actor", "privileged", "wm"]}


def test_two_iteration_training_end_to_end_with_resume_export_and_play(g1, tmp_path):
    labels = tmp_path / "labels"
    save_standing_labels(g1, labels, num_frames=40)
    run = tmp_path / "run"
    cli = CliRunner()
    args = [
        "ppo",
        str(labels),
        "--clip",
        "stand",
        "--out",
        str(run),
        "--num-envs",
        "4",
        "--iterations",
        "2",
        "--save-interval",
        "1",
    ]
    res = cli.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert [p.name for p in checkpoints(run)] == ["model_0.pt", "model_1.pt"]
    assert list(run.glob("events.out.tfevents.*"))
    saved = json.loads((run / "run.json").read_text())
    assert saved["clip_id"] == "stand" and saved["env"]["decimation"] == 4
    summary = json.loads((run / "summary.json").read_text())
    for k in ("mean_return", "mean_length_steps"):
        assert np.isfinite(summary["initial"][k]) and np.isfinite(summary["final"][k])
    assert 1 <= summary["final"]["mean_length_steps"] <= 39

    # The exported actor is the checkpoint's deterministic policy.
    desc = json.loads((run / "exported" / "policy.json").read_text())
    assert desc["actor_size"] == 765 and desc["joint_names"] == list(g1.joint_names)
    jit = torch.jit.load(str(run / "exported" / "policy.pt"))
    x = torch.randn(3, desc["actor_size"])
    ck = torch.load(checkpoints(run)[-1], weights_only=True)
    from wmtrain.ppo import load_policy

    policy, env = load_policy(run)
    from tensordict import TensorDict

    td = TensorDict({"actor": x, "privileged": torch.zeros(3, 7)}, batch_size=[3])
    with torch.inference_mode():
        np.testing.assert_allclose(jit(x).numpy(), policy(td).numpy(), atol=1e-5)
    assert "actor_state_dict" in ck
    onnx_path = run / "exported" / "policy.onnx"
    if onnx_path.is_file():
        import onnxruntime as ort

        sess = ort.InferenceSession(str(onnx_path))
        out = sess.run(None, {"obs": x[:1].numpy()})[0]  # rsl_rl exports a batch of one
        np.testing.assert_allclose(out, jit(x[:1]).detach().numpy(), atol=1e-4)

    # Refuses to overwrite; resumes on request and continues the iteration count.
    res = cli.invoke(app, args)
    assert res.exit_code == 1 and "--resume" in res.output
    res = cli.invoke(
        app,
        ["ppo", str(labels), "--clip", "stand", "--out", str(run), "--iterations", "1", "--resume", "--num-envs", "4"],
    )
    assert res.exit_code == 0, res.output
    assert checkpoints(run)[-1].name == "model_2.pt"

    # play writes a rerun recording.
    rrd = tmp_path / "play.rrd"
    res = cli.invoke(app, ["play", str(run), "--save", str(rrd), "--steps", "10"])
    assert res.exit_code == 0, res.output
    assert rrd.read_bytes()[:4] == b"RRF2" and rrd.stat().st_size > 10_000


def test_ppo_rejects_unknown_clip(g1, tmp_path):
    labels = tmp_path / "labels"
    save_standing_labels(g1, labels, num_frames=20)
    res = CliRunner().invoke(
        app, ["ppo", str(labels), "--clip", "nope", "--out", str(tmp_path / "run"), "--iterations", "1"]
    )
    assert res.exit_code == 1 and "nope" in res.output
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("device", ["tpu"])
def test_ppo_rejects_bad_device(g1, tmp_path, device):
    res = CliRunner().invoke(
        app, ["ppo", str(tmp_path), "--clip", "x", "--out", str(tmp_path / "r"), "--device", device]
    )
    assert res.exit_code == 1 and "device" in res.output
