"""Benchmark of ``wmlabel annotate``'s library call: frames/s on one core and peak memory.

A scripted sit-down motion of the 23-DOF G1 onto a 0.25 m chair (stand, sit, stay seated) is
tiled to ``--frames`` frames and annotated with the load rule and with the contact rule.
Run: /work/venv/bin/python bench/annotate.py [--frames 20000]
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--robot", default="g1_23dof")
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per case; the fastest is reported (the machine may be shared)"
    )
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from wmlabel.annotate import AnnotateConfig, annotate
    from wmlabel.annotate.contacts import ContactReplay
    from wmlabel.robots import get_profile
    from wmlabel.testing.scripted import scripted_scene, sit_motion

    p = get_profile(args.robot)
    base = sit_motion(p, 0.25)
    reps = int(np.ceil(args.frames / base.num_frames))
    motion = base.replace(
        root_pos_m=np.tile(base.root_pos_m, (reps, 1))[: args.frames],
        root_quat_wxyz=np.tile(base.root_quat_wxyz, (reps, 1))[: args.frames],
        dof_pos_rad=np.tile(base.dof_pos_rad, (reps, 1))[: args.frames],
        dof_vel_rad_s=np.tile(base.dof_vel_rad_s, (reps, 1))[: args.frames],
    )
    scene = scripted_scene(base)
    T = motion.num_frames
    # the same clip with 0.2 mm of root jitter per frame: no two frames share contact points, so
    # the reuse of a held pose's hull and force balance never applies (the worst case)
    rng = np.random.default_rng(0)
    jittered = motion.replace(root_pos_m=motion.root_pos_m + rng.normal(scale=2e-4, size=motion.root_pos_m.shape))
    print(f"robot {p.name} ({p.num_dof} DOF), scene chair 0.25 m, {T} frames, 1 process, best of {args.repeat}")
    for rule, clip, label in (
        ("load", motion, "scripted"),
        ("contact", motion, "scripted"),
        ("load", jittered, "jittered"),
        ("contact", jittered, "jittered"),
    ):
        motion_r = clip
        cfg = AnnotateConfig(support_rule=rule)
        replay = ContactReplay(p, scene, cfg.contact_distance_m)
        t_replay = dt = float("inf")
        qpos = p.qpos_from(motion_r.root_pos_m, motion_r.root_quat_wxyz, motion_r.dof_pos_rad)
        for _ in range(max(args.repeat, 1)):
            t0 = time.perf_counter()
            raw = replay.run(qpos)
            t_replay = min(t_replay, time.perf_counter() - t0)
            t0 = time.perf_counter()
            labels = annotate(motion_r, p, scene, cfg, replay=replay)
            dt = min(dt, time.perf_counter() - t0)
        frac = labels.metadata["summary"]["weightless_fraction"]
        print(
            f"{label:9s} {rule:8s} rule: {T / dt:9.0f} frames/s end to end (replay alone {T / t_replay:9.0f} frames/s, "
            f"{len(raw.frame)} raw contacts); weightless {100 * frac:.0f}% of frames"
        )
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak memory (max RSS): {peak_mib:.0f} MiB")


if __name__ == "__main__":
    main()
