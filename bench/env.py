"""Environment steps/s of the G1 tracking environment on this machine's cores, per stepping back end.

    /work/venv/bin/python bench/env.py [--num-envs 64] [--steps 100] [--backend cpu|warp] [--device cpu|cuda]

Prints, for each back end (MuJoCo's threaded rollout, a thread pool over mj_step, a plain loop):
control steps/s (all environments together), physics-only µs per 5 ms step, and peak memory.
Domain randomisation and pushes are on (as in training); actions are small random offsets.
``--backend warp`` (issue 13) measures the MuJoCo Warp back end instead (all environments one batched
model; ``--device cuda`` on a GPU, Warp's CPU device otherwise) and prints device memory on a GPU.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def physics_only_us(profile, n: int = 2000) -> float:
    """µs per bare mj_step of the robot on flat ground, PD servo holding the default pose."""
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.mujoco_env import actuator_ids, build_sim_model

    m = build_sim_model(profile, None, EnvConfig())
    d = mujoco.MjData(m)
    d.qpos[:] = profile.default_qpos()
    d.ctrl[actuator_ids(m, profile)] = profile.default_pose_rad
    for _ in range(200):
        mujoco.mj_step(m, d)
    t = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--backend", choices=("cpu", "warp"), default="cpu")  # [warp backend]
    ap.add_argument("--device", default="cpu")  # [warp backend] torch/Warp device of the warp back end
    args = ap.parse_args()

    from conftest import standing_motion
    from wmlabel.robots import get_profile
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.reference import reference_from_motion
    from wmtrain.env.vec_env import G1TrackingEnv

    torch.set_num_threads(1)
    profile = get_profile("g1_23dof")
    ref = reference_from_motion(standing_motion(profile, 500, 50.0), profile, 0.02)
    cores = os.cpu_count()
    us = physics_only_us(profile)
    print(f"cores: {cores}; physics alone: {us:.1f} µs per 5 ms step (one core) → ceiling {1e6 / (4 * us):.0f} control steps/s per core")
    rng = np.random.default_rng(0)
    results = {}
    steppings = ("rollout", "threads", "loop") if args.backend == "cpu" else ("warp",)  # [warp backend]
    for backend in steppings:
        if backend == "warp":  # [warp backend]
            t0 = time.perf_counter()
            env = G1TrackingEnv(ref, EnvConfig(), num_envs=args.num_envs, seed=0, profile=profile, device=args.device, backend="warp")
            print(f"warp: model upload + first kernels {time.perf_counter() - t0:.1f} s (device {env.physics.device})")
        else:
            env = G1TrackingEnv(ref, EnvConfig(stepping=backend), num_envs=args.num_envs, seed=0, profile=profile)
        acts = [torch.as_tensor(rng.normal(0, 0.3, (args.num_envs, profile.num_dof)), dtype=torch.float32, device=args.device if backend == "warp" else "cpu") for _ in range(args.steps)]
        for a in acts[:10]:
            env.step(a)
        t = time.perf_counter()
        for a in acts:
            env.step(a)
        dt = time.perf_counter() - t
        sps = args.num_envs * args.steps / dt
        results[backend] = sps
        env.close()
        print(f"{backend:>8}: {sps:8.0f} env steps/s ({args.num_envs} envs, {args.steps} steps, {dt / args.steps * 1e3:.2f} ms per vector step)")
        if backend == "warp" and env.physics.device.startswith("cuda"):  # [warp backend] device memory in use
            import warp as wp

            dev = wp.get_device(env.physics.device)
            print(f"    GPU memory in use: {(dev.total_memory - dev.free_memory) / 2**30:.2f} GiB of {dev.total_memory / 2**30:.1f} GiB")
    best = max(results, key=results.get)
    print(f"fastest: {best}")
    print(f"peak memory (ru_maxrss): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
