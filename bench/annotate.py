"""Benchmark of ``wmlabel annotate``'s library call: frames/s on one core and peak memory.

A scripted sit-down motion of the 23-DOF G1 onto a 0.25 m chair (stand, sit, stay seated) is
tiled to ``--frames`` frames and annotated with the load rule and with the contact rule.

Then the two hand-written fast paths against the libraries they replace, on the jittered clip's own contacts
(no two frames alike): the support polygons S(t) by the batched gift wrapping (``geometry.hulls_by_frame``)
against ``scipy.spatial.ConvexHull`` frame by frame (``geometry.convex_hull_xy``), and the force balance's ridge
NNLS by the batched dual Newton (``support.load_shares_flat``) against ``scipy.optimize.nnls`` on the stacked
system frame by frame (``support.load_shares`` / ``ridge_nnls``), with the largest deviation.
Run: python bench/annotate.py [--frames 20000]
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
        replay = ContactReplay(p, scene, cfg.replay_distance_m)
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
    _fast_paths_vs_libraries(p, scene, jittered, args.repeat)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak memory (max RSS): {peak_mib:.0f} MiB")


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _fast_paths_vs_libraries(p, scene, motion, repeat: int) -> None:
    """Hulls and ridge NNLS: the fast paths and the scipy references on the same per-frame inputs."""
    from wmlabel.annotate import AnnotateConfig
    from wmlabel.annotate.contacts import ContactReplay
    from wmlabel.annotate.support import load_shares, load_shares_flat
    from wmlabel.geometry import convex_hull_xy, hulls_by_frame

    cfg = AnnotateConfig()
    raw = ContactReplay(p, scene, cfg.replay_distance_m).run(
        p.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    )
    T = raw.num_frames
    foot = np.isin(raw.body, [p.model.body(b).id for b in p.foot_bodies]) & (raw.normal[:, 2] > 0.7)
    xy, fr = raw.pos_m[foot, :2], raw.frame[foot]
    t_fast, fast = _best(lambda: hulls_by_frame(xy, fr, T), repeat)
    starts = np.searchsorted(fr, np.arange(T + 1))
    t_lib, lib = _best(lambda: [convex_hull_xy(xy[starts[t] : starts[t + 1]]) for t in range(T)], repeat)
    same = all(np.array_equal(a, b) for a, b in zip(fast, lib))
    n_pts = np.diff(starts)
    print(
        f"support polygons, {T} frames of {n_pts[n_pts > 0].mean():.0f} sole points: batched gift wrapping "
        f"{T / t_fast:9.0f} frames/s, scipy ConvexHull per frame {T / t_lib:9.0f} frames/s "
        f"(x{t_lib / t_fast:.1f}); identical hulls: {same}"
    )
    # the force balance of every frame with a contact other than the feet and a foot contact (the load rule's)
    nonfoot_frames = np.unique(raw.frame[~np.isin(raw.body, [p.model.body(b).id for b in p.foot_bodies])])
    frames = np.intersect1d(nonfoot_frames, np.unique(raw.frame[foot]))
    sel = np.flatnonzero(np.isin(raw.frame, frames))
    owner = np.searchsorted(frames, raw.frame[sel])
    P, N, B, C = raw.pos_m[sel], raw.normal[sel], raw.body[sel], raw.com_pos_m[frames]
    mu, r = scene.friction, cfg.load_regularization
    t_batch, batch = _best(lambda: load_shares_flat(P, N, owner, C, mu, r, bodies=B), repeat)
    offs = np.searchsorted(owner, np.arange(len(frames) + 1))

    def per_frame():
        return np.concatenate(
            [load_shares(P[a:b], N[a:b], C[f], mu, r, B[a:b]) for f, (a, b) in enumerate(zip(offs, offs[1:]))]
        )

    t_sp, ref = _best(per_frame, repeat)
    F, k = len(frames), np.diff(offs).mean()
    print(
        f"force balance, {F} frames of {k:.0f} contact points ({4 * k:.0f} cone edges): batched dual Newton "
        f"{F / t_batch:9.0f} frames/s, scipy nnls on the stacked system per frame {F / t_sp:9.0f} frames/s "
        f"(x{t_sp / t_batch:.0f}); largest share difference {np.abs(batch - ref).max():.1e}"
    )


if __name__ == "__main__":
    main()
