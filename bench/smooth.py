"""Throughput of wmlabel.smooth on one core: frames/s and peak memory.

Run: python bench/smooth.py [--frames N] [--repeats R]
Target: over 100,000 frames/s per core for the default configuration.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

# One core: keep BLAS/OpenMP from spreading the work (the figure is "per core").
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

from wmlabel import rotations as rot  # noqa: E402
from wmlabel.motion import RobotMotion  # noqa: E402
from wmlabel.robots import get_profile  # noqa: E402
from wmlabel.smooth import SmoothConfig, smooth  # noqa: E402


def synthetic_clip(profile, frames: int, fps: float) -> RobotMotion:
    rng = np.random.default_rng(0)
    t = np.arange(frames) / fps
    dof = (
        profile.default_pose_rad
        + 0.3 * np.sin(2 * np.pi * 0.5 * t)[:, None]
        + 0.01 * rng.standard_normal((frames, profile.num_dof))
    )
    root = np.stack([0.2 * t, np.zeros(frames), 0.76 + 0.01 * rng.standard_normal(frames)], axis=1)
    quat = rot.quat_from_rotvec(np.stack([0.05 * rng.standard_normal(frames), np.zeros(frames), 0.3 * t], axis=1))
    return RobotMotion("bench", fps, profile.name, list(profile.joint_names), root, quat, dof)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=200_000)
    ap.add_argument("--fps", type=float, default=50.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--profile", default="g1_23dof")
    args = ap.parse_args()
    profile = get_profile(args.profile)
    clip = synthetic_clip(profile, args.frames, args.fps)
    configs = {
        "default (factor 2, w=3, m=3, mean, compensated)": SmoothConfig(),
        "paper order, pick, no compensation": SmoothConfig(
            downsample_method="pick", median_first=False, lag_compensation=False
        ),
        "w=9, m=5": SmoothConfig(ma_window_samples=9, median_window_samples=5),
    }
    print(f"{args.frames} frames x {profile.num_dof} joints at {args.fps:g} fps, best of {args.repeats}")
    print("  (frames/s by CPU time of this process, i.e. per core; wall-clock figure in brackets)")
    for name, cfg in configs.items():
        smooth(clip, profile, cfg)  # warm-up (imports, caches)
        runs = [_timed(lambda c=cfg: smooth(clip, profile, c)) for _ in range(args.repeats)]
        cpu = min(r[0] for r in runs)
        wall = min(r[1] for r in runs)
        print(
            f"  {name:50s} {args.frames / cpu:12,.0f} frames/s  ({args.frames / wall:,.0f} wall; {cpu * 1e3:.0f} ms "
            f"CPU)"
        )
    tracemalloc.start()
    smooth(clip, profile, SmoothConfig())
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"  peak traced memory of one default call: {peak / 2**20:.1f} MiB ({peak / args.frames:.0f} bytes/frame)")
    print(f"  process peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


def _timed(fn) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one call. CPU time is robust to other processes sharing the cores."""
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - t0


if __name__ == "__main__":
    main()
