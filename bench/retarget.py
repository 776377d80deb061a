"""Retarget throughput and quality, one CPU core.

1. Frames/s per core end to end (read + FK + targets + IK + quality + Parquet write) and peak memory, on
   the CMU sample and a 10-minute synthetic clip, default solver (after one warm-up clip, so one-time
   imports are not counted as per-clip work).
2. Per clip, at the source rate: the shared samples, the arm-heavy clips of ``wmlabel.testing.arm_clips``
   (fast swings, arms overhead, reaching across the body, squats with the arms forward) and a hard clip (the
   squat / arms clip for ``--hard-seconds``, default 100 s at 120 fps = 12,000 frames): the figures of the
   quality report (keypoint error overall and per body group, legs / arms; jitter, flips, ankle skate per
   foot, root speed max, limit violations, soles > 1 cm under the floor) for the default solver and the mink
   reference, and the human's own figures from the ingested keypoints. Frames/s per core is end to end
   (read + retarget + quality + Parquet write; the synthetic clips have no file to read).
3. GMR side by side when a GMR checkout is given (``--gmr DIR`` or ``$GMR_DIR``; github YanjieZe/GMR,
   unmodified, never a dependency of the package): fed the same ingested keypoints, every frame, timed on
   the same core right after our solve of the clip (the machine's speed drifts; the ratio is what holds);
   its figures computed with the same metric functions. Then per clip the bars: keypoint error <= 0.8x GMR's,
   legs and arms each <= GMR's, jitter <= GMR's, no flips, end to end >= 8x GMR's IK alone. Skipped with a
   message otherwise.

    python bench/retarget.py [--skip-mink] [--gmr DIR] [--hard-seconds S] [--quick]

``--quick``: the hard clip at 20 s and no throughput section. ``--ablation``: only the table of which term holds
the arms back and what keeps the solve smooth (the default solve against the old firm rest pull, no rest pull, no
temporal prior, stage 1 on more frames, no soft joint limits) on the arm clips and the shared samples.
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
SAMPLES = ("amass_dmpl_sample.npz", "cmu_131_01.bvh", "gvhmr_tennis_hmr4d_results.pt")
COLUMNS = (
    f"{'clip, system':34s} {'frames':>6s} {'f/s/core':>8s} {'kp err m':>8s} {'legs m':>7s} {'arms m':>7s} "
    f"{'jitter':>7s} {'flips':>5s} {'skate L/R m/s':>13s} {'root max':>8s} {'lim':>4s} {'sole<-1cm':>9s}"
)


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
    from wmlabel import rotations as rot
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
    turn = rot.rotation_from_wxyz(rot.quat_from_rotvec(np.outer(yaw, [0.0, 0.0, 1.0])))
    go = (turn * rot.rotation_from_wxyz(rot.quat_from_rotvec([np.pi / 2, 0.0, 0.0]))).as_rotvec()
    fwd = np.stack([np.sin(yaw), -np.cos(yaw), 0 * yaw], 1)
    tr = np.cumsum(fwd * 0.8 / fps, axis=0) + np.array([0, 0, 0.92])
    return human_motion_from_smpl(go, bp, tr, fps, "synthetic_10min", neutral_skeleton(1.75))


def figures(profile, motion) -> dict:
    """The quality figures of a motion with the project's metric functions (independent of the solver),
    and the fraction of frames with a sole point more than 1 cm under the floor (z = 0)."""
    from wmlabel.retarget import metrics as mt
    from wmlabel.retarget.quality import replay_with_soles, sole_lowest_z_m

    q = np.concatenate([motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad], axis=1)
    rep = replay_with_soles(profile, q)
    feet = rep.body_pos([profile.feet[s].body for s in ("left", "right")])
    low = sole_lowest_z_m(profile, rep).min(axis=1)
    lo, hi = profile.joint_limits_rad.T
    return {
        "jitter": mt.jitter_rad_frame2(motion.dof_pos_rad),
        "flips": int(mt.flip_frames(motion.dof_pos_rad).sum()),
        "skate": [mt.ground_skate_m_s(feet[:, k], motion.fps) for k in range(2)],
        "root": mt.root_speed_max_m_s(motion.root_pos_m, motion.fps),
        "lim": int(np.sum((motion.dof_pos_rad < lo - 1e-6) | (motion.dof_pos_rad > hi + 1e-6))),
        "sole": float(np.mean(low < -0.01)),
    }


def row(label, n, fps_core, kp, f) -> str:
    """One table row; ``kp``: (overall, legs, arms) keypoint errors in m."""
    sk = f"{f['skate'][0]:.3f}/{f['skate'][1]:.3f}"
    return (
        f"{label:34s} {n:6d} {fps_core:8.0f} {kp[0]:8.4f} {kp[1]:7.4f} {kp[2]:7.4f} {f['jitter']:7.4f} "
        f"{f['flips']:5d} {sk:>13s} {f['root']:8.2f} {f['lim']:4d} {f['sole']:9.3f}"
    )


def gmr_module(path: str | None):
    """GMR's ``motion_retarget`` module from a checkout, without running its package ``__init__`` (which
    imports its viewer); None with a message when it cannot be loaded."""
    import importlib
    import types

    if not path or not (Path(path) / "general_motion_retargeting" / "motion_retarget.py").is_file():
        print("GMR: skipped (give a checkout of github YanjieZe/GMR with --gmr DIR or $GMR_DIR)")
        return None
    pkg = types.ModuleType("general_motion_retargeting")
    pkg.__path__ = [str(Path(path) / "general_motion_retargeting")]
    sys.modules["general_motion_retargeting"] = pkg
    try:
        return importlib.import_module("general_motion_retargeting.motion_retarget")
    except Exception as exc:  # noqa: BLE001 - a peer's checkout: report and go on
        print(f"GMR: skipped ({type(exc).__name__}: {exc})")
        return None


def run_gmr(mr, human, profile):
    """GMR on the ingested keypoints (SMPL-named joints; orientations turned back from the canonical body
    frame to SMPL's joint frame, q_smpl = q_canonical ⊗ C⁻¹), every frame. → (RobotMotion, IK seconds)."""
    from wmlabel import rotations as rot
    from wmlabel.ingest.skeleton import CANONICAL_TO_SMPL
    from wmlabel.motion import RobotMotion

    g = mr.GeneralMotionRetargeting("smplx", "unitree_g1", actual_human_height=float(human.subject_height_m))
    c_inv = rot.quat_conj(rot.quat_from_matrix(CANONICAL_TO_SMPL))
    quat = rot.quat_mul(human.joint_quat_wxyz, np.broadcast_to(c_inv, human.joint_quat_wxyz.shape))
    names = list(human.joint_names)
    qadr = [g.model.jnt_qposadr[g.model.joint(f"{n}_joint").id] for n in profile.joint_names]
    out = np.zeros((human.num_frames, 7 + len(qadr)))
    t0 = time.process_time()
    for t in range(human.num_frames):
        frame = {n: (human.joint_pos_m[t, k].copy(), quat[t, k].copy()) for k, n in enumerate(names)}
        q = g.retarget(frame)
        out[t] = np.r_[q[:7], q[qadr]]
    ik_s = time.process_time() - t0
    motion = RobotMotion(
        clip_id=human.clip_id,
        fps=human.fps,
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=out[:, :3],
        root_quat_wxyz=rot.quat_continuous(out[:, 3:7]),
        dof_pos_rad=out[:, 7:],
        metadata={},
    )
    return motion, ik_s


def gmr_keypoint_error(profile, motion, human) -> tuple[float, float, float]:
    """(overall, legs, arms) mean ‖scaled human target − robot body origin‖ over the bodies the default body
    map tracks in stage 2, with the targets built by this project's scaling (the quality report's definition)."""
    from wmlabel.retarget import default_config
    from wmlabel.retarget.quality import keypoint_error_per_group_m, sole_points_local
    from wmlabel.retarget.targets import build_targets
    from wmlabel.robots.kinematics import replay

    cfg = default_config(profile)
    tg = build_targets(human, cfg, sole_points_local(profile))
    pw = np.array([b.w2[0] > 0 for b in cfg.bodies])
    q = np.concatenate([motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad], axis=1)
    pos = replay(profile.model, q).body_pos([b.body for b in cfg.bodies])
    err = np.linalg.norm(pos - tg.pos, axis=-1)[:, pw]
    g = keypoint_error_per_group_m(cfg, err)
    return float(err.mean()), g["legs"], g["arms"]


def _kp(rep: dict) -> tuple[float, float, float]:
    return rep["keypoint_error_mean_m"], rep["keypoint_error_legs_mean_m"], rep["keypoint_error_arms_mean_m"]


def bench_clips(hard_seconds: float | None) -> list[tuple[str, object]]:
    """(name, source) per clip: a shared sample's path, or a synthetic HumanMotion; the hard clip unless None."""
    from wmlabel.testing.arm_clips import ARM_CLIPS, arm_clip

    out: list[tuple[str, object]] = [(n, SHARED / n) for n in SAMPLES]
    out += [(n, arm_clip(n)) for n in ARM_CLIPS]
    if hard_seconds is not None:
        hard = arm_clip("squat_arms_forward", seconds=hard_seconds, fps=120.0)
        out.append(("hard: squat_arms_forward 120 fps", hard))
    return out


def _bars(kp, gmr_kp, f, gmr_f, ratio) -> str:
    checks = {
        "kp<=0.8xGMR": kp[0] <= 0.8 * gmr_kp[0],
        "legs<=GMR": kp[1] <= gmr_kp[1],
        "arms<=GMR": kp[2] <= gmr_kp[2],
        "jitter<=GMR": f["jitter"] <= gmr_f["jitter"],
        "0 flips": f["flips"] == 0,
        ">=8xGMR IK": ratio >= 8.0,
    }
    return "  ".join(f"{k} {'ok' if v else 'NO'}" for k, v in checks.items())


def sample_table(profile, methods, mr, hard_seconds: float) -> list[str]:
    """The per-clip table (printed as it goes); returns the bar lines (printed at the end)."""
    from wmlabel.ingest import read_source
    from wmlabel.motion import save_robot_motion
    from wmlabel.retarget import default_config, retarget
    from wmlabel.retarget.metrics import human_figures

    print(
        "\nper clip, source rate ("
        + ", ".join(methods)
        + (", GMR" if mr else "")
        + "); f/s/core end to end (GMR: IK alone); kp err overall / legs / arms m; jitter rad/frame², root max m/s"
    )
    print(COLUMNS)
    out_dir = Path(tempfile.mkdtemp(prefix="bench_retarget_clips_"))
    bars = []
    for name, source in bench_clips(hard_seconds):
        if isinstance(source, Path):
            if not source.is_file():
                print(f"{name}: not present, skipped")
                continue
            read_source(source)  # warm-up: the reader's imports (torch for .pt) are paid once per process
            t0 = time.process_time()
            src = read_source(source)[0]
            read_s = time.process_time() - t0
        else:
            src, read_s = source, 0.0
        hf = human_figures(src)
        print(
            f"{name[:26] + ', human':34s} {src.num_frames:6d} {'':8s} {'':8s} {'':7s} {'':7s} {'':7s} {'':5s} "
            f"{hf['ankle_skate_m_s']['left']:.3f}/{hf['ankle_skate_m_s']['right']:.3f} "
            f"{hf['pelvis_speed_max_m_s']:8.2f}"
        )
        ours = None
        for method in methods:
            cfg = default_config(profile)
            cfg.method = method
            t0 = time.process_time()
            m, rep = retarget(src, profile, cfg)
            save_robot_motion(m, out_dir / f"{m.clip_id}.parquet")
            cpu = time.process_time() - t0 + read_s
            f = figures(profile, m)
            print(row(f"{name[:26]}, {method}", m.num_frames, m.num_frames / cpu, _kp(rep), f), flush=True)
            if method == "dls":
                ours = (m.num_frames / cpu, _kp(rep), f)
        if mr is not None:
            m, ik_s = run_gmr(mr, src, profile)
            gkp, gf = gmr_keypoint_error(profile, m, src), figures(profile, m)
            print(row(f"{name[:26]}, GMR", m.num_frames, m.num_frames / ik_s, gkp, gf), flush=True)
            if ours is not None:
                ratio = ours[0] / (m.num_frames / ik_s)
                bars.append(
                    f"{name[:34]:34s} kp {ours[1][0] / gkp[0]:.2f}x legs {ours[1][1] / gkp[1]:.2f}x "
                    f"arms {ours[1][2] / gkp[2]:.2f}x jitter {ours[2]['jitter'] / gf['jitter']:.2f}x "
                    f"speed {ratio:.1f}x GMR IK | " + _bars(ours[1], gkp, ours[2], gf, ratio)
                )
    return bars


#: (label, config overrides) of the ablation table
ABLATION = (
    ("default", {}),
    ("rest pull 0.03 while tracking", {"rest_weight": 0.03}),
    ("no rest pull", {"rest_weight": 0.0, "first_frame_rest_weight": 0.0}),
    ("rest pull in frame 0 only", {"rest_weight": 0.0}),
    ("no temporal prior", {"accel_weight": 0.0, "velocity_weight": 0.0}),
    ("stage 1 every frame", {"stage1_skip_cost": 0.0}),
    ("stage 1 where its cost > 1", {"stage1_skip_cost": 1.0}),
    ("no soft joint limits", {"limit_weight": 0.0}),
)


def ablation(profile) -> None:
    """Keypoint error overall / legs / arms, jitter and flips per clip and per variant of the default config."""
    from wmlabel.ingest import read_source
    from wmlabel.retarget import default_config, retarget

    print(f"{'clip, variant':52s} {'kp err m':>8s} {'legs m':>7s} {'arms m':>7s} {'jitter':>7s} {'flips':>5s}")
    for name, source in bench_clips(None):
        if isinstance(source, Path):
            if not source.is_file():
                continue
            source = read_source(source)[0]
        for label, over in ABLATION:
            cfg = default_config(profile)
            for k, v in over.items():
                setattr(cfg, k, v)
            _, rep = retarget(source, profile, cfg)
            kp = _kp(rep)
            print(
                f"{name[:22] + ', ' + label:52s} {kp[0]:8.4f} {kp[1]:7.4f} {kp[2]:7.4f} "
                f"{rep['jitter_rad_frame2']:7.4f} {rep['flips']:5d}",
                flush=True,
            )


def _throughput(label: str, n: int, cpu: float, rep: dict) -> str:
    return f"{label:34s} {n:7d} {cpu:7.2f} {n / cpu:14.0f} {rep['keypoint_error_mean_m']:9.4f} {peak_mb():8.0f}"


def main() -> None:
    from wmlabel.robots import get_profile

    profile = get_profile("g1_23dof")
    if "--ablation" in sys.argv:
        ablation(profile)
        return
    out = Path(tempfile.mkdtemp(prefix="bench_retarget_"))
    end_to_end(synthetic_clip(minutes=0.05), profile, out)  # warm-up: imports and first-call costs, not per-clip work
    quick = "--quick" in sys.argv
    hard_s = float(sys.argv[sys.argv.index("--hard-seconds") + 1]) if "--hard-seconds" in sys.argv else 100.0
    if quick and "--hard-seconds" not in sys.argv:
        hard_s = 20.0
    if not quick:
        print(f"{'case':34s} {'frames':>7s} {'cpu s':>7s} {'frames/s/core':>14s} {'kp err m':>9s} {'peak MB':>8s}")
        cmu = SHARED / "cmu_131_01.bvh"
        if cmu.is_file():
            n, cpu, rep = end_to_end(cmu, profile, out)
            print(_throughput("CMU 131_01 (120 fps), end to end", n, cpu, rep))
        n, cpu, rep = end_to_end(synthetic_clip(), profile, out)
        print(_throughput("synthetic 10 min (30 fps)", n, cpu, rep))
    gmr_dir = sys.argv[sys.argv.index("--gmr") + 1] if "--gmr" in sys.argv else os.environ.get("GMR_DIR")
    mr = gmr_module(gmr_dir)
    bars = sample_table(profile, ["dls"] if "--skip-mink" in sys.argv else ["dls", "mink"], mr, hard_s)
    if bars:
        print("\nbars per clip (dls against GMR, the ratios measured in this run)")
        print("\n".join(bars))


if __name__ == "__main__":
    main()
