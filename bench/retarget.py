"""Retarget throughput: frames/s per CPU core end to end (read + FK + IK + write) and peak memory,
on the CMU sample and a 10-minute synthetic clip; plus the fast DLS path's mean keypoint error
against the mink reference solve run to convergence (same targets, same limits).

    /work/venv/bin/python bench/retarget.py [--skip-mink]
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: keep BLAS single-threaded
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
SHARED = REPO.parent / "shared" / "data"


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def end_to_end(path_or_human, profile, out_dir: Path, fps=None):
    from wmlabel.ingest import read_source
    from wmlabel.motion import save_robot_motion
    from wmlabel.retarget import retarget

    t0 = time.process_time()
    humans = read_source(path_or_human) if isinstance(path_or_human, Path) else [path_or_human]
    n = 0
    for h in humans:
        m, rep = retarget(h, profile, fps=fps)
        save_robot_motion(m, out_dir / f"{m.clip_id}.parquet")
        n += m.num_frames
    cpu = time.process_time() - t0
    return n, cpu, rep


def synthetic_clip(minutes=10.0, fps=30.0):
    from scipy.spatial.transform import Rotation as R

    from wmlabel.ingest.skeleton import human_motion_from_smpl, neutral_skeleton

    T = int(minutes * 60 * fps)
    t = np.arange(T) / fps
    bp = np.zeros((T, 21, 3))
    bp[:, 0, 0] = 0.4 * np.sin(2 * np.pi * 0.9 * t)
    bp[:, 1, 0] = -0.4 * np.sin(2 * np.pi * 0.9 * t)
    bp[:, 3, 0] = 0.4 * np.clip(np.sin(2 * np.pi * 0.9 * t), 0, None)
    bp[:, 4, 0] = 0.4 * np.clip(-np.sin(2 * np.pi * 0.9 * t), 0, None)
    bp[:, 15, 2] = -1.0 + 0.3 * np.sin(2 * np.pi * 0.5 * t)  # arms down-ish, waving
    bp[:, 16, 2] = 1.0 - 0.3 * np.sin(2 * np.pi * 0.5 * t)
    yaw = 0.2 * t  # slowly turning walk
    go = (R.from_euler("z", yaw[:, None]) * R.from_euler("x", np.pi / 2)).as_rotvec()
    fwd = np.stack([np.sin(yaw), -np.cos(yaw), 0 * yaw], 1)
    tr = np.cumsum(fwd * 0.8 / fps, axis=0) + np.array([0, 0, 0.92])
    return human_motion_from_smpl(go, bp, tr, fps, "synthetic_10min", neutral_skeleton(1.75))


def main() -> None:
    from wmlabel.robots import get_profile

    profile = get_profile("g1_23dof")
    out = Path(tempfile.mkdtemp(prefix="bench_retarget_"))
    print(f"{'case':34s} {'frames':>7s} {'cpu s':>7s} {'frames/s/core':>14s} {'kp err m':>9s} {'peak MB':>8s}")
    cmu = SHARED / "cmu_131_01.bvh"
    if cmu.is_file():
        n, cpu, rep = end_to_end(cmu, profile, out)
        print(f"{'CMU 131_01 (120 fps)':34s} {n:7d} {cpu:7.2f} {n / cpu:14.0f} {rep['keypoint_error_mean_m']:9.4f} {peak_mb():8.0f}")
    h = synthetic_clip()
    n, cpu, rep = end_to_end(h, profile, out)
    print(f"{'synthetic 10 min (30 fps)':34s} {n:7d} {cpu:7.2f} {n / cpu:14.0f} {rep['keypoint_error_mean_m']:9.4f} {peak_mb():8.0f}")
    if "--skip-mink" in sys.argv:
        return
    # fast path vs the reference mink solve run to convergence, on the real SMPL samples
    from wmlabel.ingest import read_source
    from wmlabel.retarget import default_config, retarget

    for name in ("amass_dmpl_sample.npz", "gvhmr_tennis_hmr4d_results.pt"):
        path = SHARED / name
        if not path.is_file():
            continue
        src = read_source(path)[0]
        for method in ("dls", "dls-nofloor", "mink"):
            cfg = default_config(profile)
            cfg.method = method.split("-")[0]
            if method == "dls-nofloor":  # the same objective as the mink reference (no sole rows)
                cfg.floor_weight = 0.0
            t0 = time.process_time()
            m, rep = retarget(src, profile, cfg)
            cpu = time.process_time() - t0
            print(f"{name[:22] + ', ' + method:34s} {m.num_frames:7d} {cpu:7.2f} {m.num_frames / cpu:14.0f} {rep['keypoint_error_mean_m']:9.4f} {peak_mb():8.0f}"
                  f"   skate {rep['foot_skate_mean_m_s']:.3f} m/s  stance sole {rep['stance_sole_height_mean_m']:.4f} m  penetration {rep['ground_penetration_max_m']:.3f} m  jitter {rep['mean_jitter_rad_frame2']:.4f} rad/frame^2")


if __name__ == "__main__":
    main()
