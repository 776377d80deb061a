"""Benchmark: WM network training throughput on CPU (the paper's network and batch), and stateful
inference latency. Prints samples/s (one sample = one timestep of one sequence) and peak memory.

    python bench/fit.py [--steps 10] [--threads 0] [--device cpu]
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=10, help="optimizer steps to time (after 2 warm-up steps)")
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = default)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sequence-frames", type=int, default=None)
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    from wmlabel.robots import get_profile
    from wmtrain import data as wdata
    from wmtrain.testing.synthetic import write_synthetic_dataset
    from wmtrain.wm.batches import gather_batch, make_epoch_data, sequence_starts
    from wmtrain.wm.config import WMConfig
    from wmtrain.wm.inference import WMInference
    from wmtrain.wm.loss import total_loss
    from wmtrain.wm.model import build_model

    cfg = WMConfig(device=args.device)
    if args.sequence_frames:
        cfg = cfg.replace(sequence_frames=args.sequence_frames)
    profile = get_profile("g1_23dof")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_synthetic_dataset(tmp, profile, num_clips=8, num_frames=300)
        ds = wdata.load_dataset(tmp)
        t_load = time.perf_counter() - t0
    torch.manual_seed(0)
    dev = torch.device(args.device)
    model = build_model(cfg, profile.num_dof).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    rng = np.random.default_rng(0)
    L, B = cfg.sequence_frames, cfg.batch_sequences

    t0 = time.perf_counter()
    ep = make_epoch_data(ds.clips, cfg, rng)
    t_aug = time.perf_counter() - t0
    pairs = sequence_starts([len(x) for x in ep.inputs], L, B * (args.steps + 2), rng)
    t_data = 0.0
    for i in range(args.steps + 2):
        if i == 2:
            t_start, t_data = time.perf_counter(), 0.0
        td = time.perf_counter()
        x, y, m = (torch.from_numpy(a).to(dev) for a in gather_batch(ep, pairs[i * B : (i + 1) * B], L))
        t_data += time.perf_counter() - td
        logits, _ = model.forward_logits(x)
        loss, _ = total_loss(logits, y, m, cfg.smoothness_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    if dev.type == "cuda":
        torch.cuda.synchronize()
    dt = time.perf_counter() - t_start
    samples = args.steps * B * L

    inf = WMInference(model, cfg.history_frames, cfg.future_frames, device=args.device)
    q = ds.clips[0].q_rad
    T = len(q)
    t0 = time.perf_counter()
    for t in range(T):
        inf.step(q[t], q[np.minimum(np.arange(t, t + cfg.future_frames), T - 1)])
    t_inf = time.perf_counter() - t0

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"device {args.device}, torch threads {torch.get_num_threads()}, model {cfg.hidden_sizes} "
        f"(lstm_layers {cfg.lstm_layers}), input {model.input_dim}"
    )
    print(
        f"load 8 synthetic clips x 300 frames: {t_load:.2f} s; epoch augmentation + windows: {t_aug * 1000:.1f} ms "
        f"({sum(len(x) for x in ep.inputs) / t_aug:.0f} timesteps/s)"
    )
    print(
        f"training: {args.steps} steps of {B} sequences x {L} timesteps in {dt:.2f} s -> {samples / dt:.0f} samples/s, "
        f"{args.steps * B / dt:.1f} sequences/s, {dt / args.steps * 1000:.0f} ms/step "
        f"(batch assembly {t_data / dt * 100:.1f} %)"
    )
    print(f"stateful inference (WMInference.step, 1 env): {T / t_inf:.0f} steps/s, {t_inf / T * 1e3:.2f} ms/step")
    print(f"peak RSS {peak_mb:.0f} MiB")


if __name__ == "__main__":
    main()
