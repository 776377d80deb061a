"""The WM network, its loss, metrics, config, and stateful inference vs the training forward pass."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from wmtrain import windows as ww
from wmtrain.wm import metrics as wm_metrics
from wmtrain.wm.config import WMConfig
from wmtrain.wm.loss import bce_loss, smoothness_loss, total_loss
from wmtrain.wm.model import WMNet, build_model

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_paper_defaults():
    c = WMConfig()
    assert (c.learning_rate, c.batch_sequences, c.dropout, c.optimizer) == (1e-4, 64, 0.1, "adam")
    assert c.hidden_sizes == [256, 256, 64] and c.lstm_layers == 2
    assert (c.history_frames, c.future_frames, c.window_frames) == (4, 5, 10)
    assert c.interval_shift_frames == 20 and c.timestep_hz == 50.0
    assert c.smoothness_weight > 0


def test_model_layout_and_shapes(g1):
    torch.manual_seed(0)
    m = build_model(WMConfig(), g1.num_dof)
    assert m.input_dim == 230
    assert (m.lstm.input_size, m.lstm.hidden_size, m.lstm.num_layers) == (230, 256, 2)
    assert m.lstm.dropout == pytest.approx(0.1)
    linears = [l for l in m.head if isinstance(l, torch.nn.Linear)]
    assert [(l.in_features, l.out_features) for l in linears] == [(256, 64), (64, 23)]
    with torch.no_grad():
        w, (h, c) = m(torch.randn(3, 17, 230))
    assert w.shape == (3, 17, 23) and h.shape == c.shape == (2, 3, 256)
    assert float(w.min()) > 0 and float(w.max()) < 1
    m29 = WMNet(29, hidden_sizes=[32, 32, 16], lstm_layers=1)
    assert m29(torch.randn(1, 4, 290))[0].shape == (1, 4, 29)
    assert m29.lstm.num_layers == 1 and len([l for l in m29.head if isinstance(l, torch.nn.Linear)]) == 3


def test_smoothness_matches_a_hand_computation():
    rng = np.random.default_rng(0)
    w = rng.random((2, 6, 3))
    hand = []
    for b in range(2):
        total = 0.0
        for i in range(3):
            for t in range(1, 6):
                total += (w[b, t, i] - w[b, t - 1, i]) ** 2
        hand.append(total / 3)
    got = smoothness_loss(torch.tensor(w))
    assert float(got) == pytest.approx(np.mean(hand), rel=1e-12)
    # a mask drops the differences that touch padding: sequence 1 only has 4 real steps
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, 4:] = False
    hand[1] = sum((w[1, t, i] - w[1, t - 1, i]) ** 2 for i in range(3) for t in range(1, 4)) / 3
    assert float(smoothness_loss(torch.tensor(w), mask)) == pytest.approx(np.mean(hand), rel=1e-12)
    assert float(smoothness_loss(torch.full((1, 5, 2), 0.3))) == 0.0


def test_bce_and_total_loss():
    torch.manual_seed(0)
    logits = torch.randn(2, 5, 4, dtype=torch.float64)
    target = torch.randint(0, 2, (2, 5, 4)).double()
    ref = torch.nn.functional.binary_cross_entropy(torch.sigmoid(logits), target)
    assert float(bce_loss(logits, target)) == pytest.approx(float(ref), rel=1e-9)
    mask = torch.ones(2, 5, dtype=torch.bool)
    mask[0, 3:] = False
    ref_m = torch.nn.functional.binary_cross_entropy(torch.sigmoid(logits)[mask], target[mask])
    assert float(bce_loss(logits, target, mask)) == pytest.approx(float(ref_m), rel=1e-9)
    loss, parts = total_loss(logits, target, mask, 0.5)
    assert parts["loss"] == pytest.approx(parts["bce"] + 0.5 * parts["smoothness"])


def _clip_q(T=80, K=23, seed=0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(0, 0.05, (T, K)), axis=0).astype(np.float32)


def test_stateful_stepping_equals_the_sequence_forward():
    from wmtrain.wm.fit import predict_clip_levels
    from wmtrain.wm.inference import WMInference

    torch.manual_seed(1)
    cfg = WMConfig(hidden_sizes=[64, 64, 32])
    model = build_model(cfg, 23)
    q = _clip_q()
    model.set_normalisation(q.mean(0), q.std(0) + 0.01)
    spec = cfg.window_spec()
    full = predict_clip_levels(model, q, spec)  # training-style forward over the whole sequence

    # truncated sequences with the state carried over give the same result
    x = torch.from_numpy(ww.build_inputs(q, spec)).unsqueeze(0)
    model.eval()
    chunks, state = [], None
    with torch.no_grad():
        for s in range(0, len(q), 25):
            w, state = model(x[:, s : s + 25], state)
            chunks.append(w[0].numpy())
    np.testing.assert_allclose(np.concatenate(chunks), full, atol=1e-5)

    # deployment: the robot's own q_t each step, the reference's next 5 frames (clamped at the end)
    inf = WMInference(model, cfg.history_frames, cfg.future_frames)
    T = len(q)
    steps = [inf.step(q[t], q[np.minimum(np.arange(t, t + 5), T - 1)]) for t in range(T)]
    np.testing.assert_allclose(np.stack(steps), full, atol=1e-5)

    # batched environments and a per-environment reset
    inf2 = WMInference(model, cfg.history_frames, cfg.future_frames, num_envs=2)
    q2 = _clip_q(seed=5)
    outs = []
    for t in range(30):
        if t == 15:
            inf2.reset([1])
        qb = np.stack([q[t], q2[t - 15] if t >= 15 else q2[t]])
        fb = np.stack([q[np.minimum(np.arange(t, t + 5), T - 1)], q[np.minimum(np.arange(t, t + 5), T - 1)] * 0])
        outs.append(inf2.step(torch.tensor(qb), torch.tensor(fb)))
    out = torch.stack(outs).numpy()
    np.testing.assert_allclose(out[:, 0], full[:30], atol=1e-5)
    # env 1 after its reset behaves like a fresh robot: compare with a fresh single-env run
    ref = WMInference(model, cfg.history_frames, cfg.future_frames)
    fresh = [ref.step(q2[t], np.zeros((5, 23), np.float32)) for t in range(15)]
    np.testing.assert_allclose(out[15:, 1], np.stack(fresh), atol=1e-5)
    with pytest.raises(ValueError):
        inf.step(q[0], q[:3])


def test_metrics_on_hand_made_cases():
    T, K = 100, 3
    target = np.ones((T, K))
    target[40:60, 0] = 0
    pred = np.ones((T, K)) * 0.9
    pred[45:65, 0] = 0.1
    assert wm_metrics.interval_iou(pred, target) == pytest.approx(15 / 25)
    t = wm_metrics.timing_errors(pred, target)
    assert t["onset_frames"] == [5] and t["offset_frames"] == [5] and t["missed"] == 0 and t["spurious"] == 0
    acc = wm_metrics.joint_accuracy(pred, target)
    assert acc.tolist() == [0.9, 1.0, 1.0]
    tp, fp, fn = wm_metrics.joint_counts(pred, target)
    f1 = wm_metrics.f1_from_counts(tp, fp, fn)
    assert f1[0] == pytest.approx(2 * 15 / (2 * 15 + 5 + 5)) and math.isnan(f1[1])
    assert wm_metrics.interval_iou(np.ones((5, 2)), np.ones((5, 2))) == 1.0
    pred2 = pred.copy()
    pred2[80:90, 2] = 0.2  # a spurious segment
    assert wm_metrics.timing_errors(pred2, target)["spurious"] == 1
    assert wm_metrics.timing_errors(np.ones((T, K)), target)["missed"] == 1
    per_clip = {"a": wm_metrics.clip_metrics(pred, target), "b": wm_metrics.clip_metrics(target, target)}
    agg = wm_metrics.aggregate(per_clip, ["j0", "j1", "j2"])
    assert agg["interval_iou"] == pytest.approx((0.6 + 1.0) / 2)
    assert agg["onset_mae_frames"] == pytest.approx(2.5) and agg["joint_f1"]["j1"] is None


def test_config_from_toml_and_errors(tmp_path):
    from wmlabel.errors import InputError

    p = tmp_path / "wm.toml"
    p.write_text("[optim]\nlearning_rate = 3e-4\nepochs = 7\n[model]\nhidden_sizes = [128, 128, 32]\n")
    c = WMConfig.from_toml(p)
    assert (c.learning_rate, c.epochs, c.hidden_sizes, c.batch_sequences) == (3e-4, 7, [128, 128, 32], 64)
    assert WMConfig.from_dict(__import__("tomllib").loads(c.to_toml())) == c
    p.write_text("[optim]\nlearnig_rate = 1e-3\n")
    with pytest.raises(InputError, match=r"unknown key 'learnig_rate' in \[WM config\] \(known: .*learning_rate") as e:
        WMConfig.from_toml(p)
    assert e.value.path == p and "\n" not in str(e.value)
    p.write_text("dropout = 1.5\n")  # a value the dataclass refuses names the file too
    with pytest.raises(InputError, match=r"dropout must be in \[0, 1\), got 1.5") as e:
        WMConfig.from_toml(p)
    assert e.value.path == p
    with pytest.raises(InputError, match="dropout"):
        WMConfig(dropout=1.5)
