"""Benchmark of ``wmlabel view --save`` and ``wmlabel plot``: frames/s and peak memory.

A scripted sit-down of the 23-DOF G1 onto a 0.25 m chair is annotated once and its labels are
tiled to ``--frames`` frames; the bench times the forward kinematics of the capsules, a whole
recording written to .rrd (load + FK + logging + file), and the labels figure.
Run: python bench/viz.py [--frames 6000]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def tile_labels(labels, reps: int):
    from wmlabel.motion import Labels

    m = labels.motion
    tile = lambda a: np.concatenate([a] * reps)  # noqa: E731
    motion = m.replace(
        root_pos_m=tile(m.root_pos_m),
        root_quat_wxyz=tile(m.root_quat_wxyz),
        dof_pos_rad=tile(m.dof_pos_rad),
        dof_vel_rad_s=tile(m.dof_vel_rad_s),
        clip_id="sit_tiled",
    )
    return Labels(
        motion=motion,
        contact_bodies=labels.contact_bodies * reps,
        contact_points_m=labels.contact_points_m * reps,
        contact_normals=labels.contact_normals * reps,
        contact_point_bodies=labels.contact_point_bodies * reps,
        supporting_bodies=labels.supporting_bodies * reps,
        com_pos_m=tile(labels.com_pos_m),
        support_polygon_xy_m=labels.support_polygon_xy_m * reps,
        com_in_support=tile(labels.com_in_support),
        weightless_interval=tile(labels.weightless_interval),
        joint_active=tile(labels.joint_active),
        wm_target=tile(labels.wm_target),
        metadata=labels.metadata,
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=6000)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from wmlabel.annotate import annotate
    from wmlabel.motion import save_labels
    from wmlabel.robots import get_profile
    from wmlabel.testing.scripted import scripted_scene, sit_motion
    from wmlabel.viz.plot import plot_labels
    from wmlabel.viz.poses import robot_poses
    from wmlabel.viz.rerun import record_file

    p = get_profile("g1_23dof")
    base_motion = sit_motion(p, 0.25)
    base = annotate(base_motion, p, scripted_scene(base_motion))
    labels = tile_labels(base, max(1, -(-args.frames // base.num_frames)))
    T = labels.num_frames
    with tempfile.TemporaryDirectory() as tmp:
        f = save_labels(labels, Path(tmp) / "sit_tiled.parquet")
        t0 = time.perf_counter()
        robot_poses(p, labels.motion)
        t_fk = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = record_file(f, Path(tmp) / "sit.rrd")
        t_rec = time.perf_counter() - t0
        size_mb = out.stat().st_size / 1e6
        t0 = time.perf_counter()
        plot_labels(labels, Path(tmp) / "labels.png")
        t_plot = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        f"clip: {T} frames ({T / labels.motion.fps:.0f} s at {labels.motion.fps:g} fps), 23 DOF, "
        f"{sum(len(c) for c in labels.contact_points_m)} contact points"
    )
    print(f"capsule FK          : {T / t_fk:10.0f} frames/s  ({t_fk:.2f} s)")
    print(f"view --save (.rrd)  : {T / t_rec:10.0f} frames/s  ({t_rec:.2f} s, {size_mb:.1f} MB file)")
    print(f"plot (labels.png)   : {t_plot:10.2f} s for the whole clip")
    print(f"peak RSS            : {peak_mb:10.0f} MB")


if __name__ == "__main__":
    main()
