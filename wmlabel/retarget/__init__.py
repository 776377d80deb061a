"""Human motion → robot motion: keypoint IK with a per-robot body map (see ``docs/retarget.md``).

Library entry point: :func:`retarget`.
"""

from __future__ import annotations

import time

import numpy as np

from wmlabel.retarget.config import BodyTarget, RetargetConfig, default_config, load_config  # noqa: F401


def retarget(human, profile, config: RetargetConfig | None = None, fps: float | None = None, stats: dict | None = None):
    """Retarget a :class:`~wmlabel.motion.HumanMotion` onto ``profile`` → (RobotMotion, quality report dict).

    ``fps``: output rate (default: the source's); the human clip is resampled first (slerp for
    rotations), so every output frame is solved and none is skipped. Ground: per clip, the lowest sole
    point (collision capsules) over the stance frames is put at z = 0.
    """
    from wmlabel import rotations as rot
    from wmlabel.motion import RobotMotion
    from wmlabel.retarget.ik import solve_dls
    from wmlabel.retarget.ik_mink import solve_mink
    from wmlabel.retarget.quality import quality_report, replay_with_soles, sole_points_local
    from wmlabel.retarget.resample import resample_human
    from wmlabel.retarget.targets import build_targets

    cfg = config if config is not None else default_config(profile)
    src_fps = float(human.fps)
    h = resample_human(human, float(fps) if fps else src_fps)
    sole_local = sole_points_local(profile)
    targets = build_targets(h, cfg, sole_local)
    st: dict = {}
    t0 = time.perf_counter()
    solver = solve_mink if cfg.method == "mink" else solve_dls
    qpos = solver(profile, cfg, targets, h.fps, st)
    ik_s = time.perf_counter() - t0
    shift = ground_shift_m(profile, cfg, targets, qpos)
    qpos[:, 2] += shift
    root_quat = rot.quat_continuous(qpos[:, 3:7] / np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True))
    md = {
        "source": dict(h.metadata.get("source", {})),
        "retarget": {
            "method": cfg.method,
            "subject_height_m": float(h.subject_height_m),
            "human_joint_names": list(h.joint_names),
            "scale": targets.scales,
            "source_fps": src_fps,
            "ground_shift_m": shift,
            "body_map": [
                {"body": b.body, "human": b.human, "frame": b.frame, "w1": list(b.w1), "w2": list(b.w2)}
                for b in cfg.bodies
            ],
            "config_path": cfg.path,
            "ingest": h.metadata.get("ingest", {}),
        },
    }
    motion = RobotMotion(
        clip_id=h.clip_id,
        fps=h.fps,
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=qpos[:, :3],
        root_quat_wxyz=root_quat,
        dof_pos_rad=qpos[:, profile.qpos_adr],
        metadata=md,
    )
    report = quality_report(profile, cfg, motion, targets, replay_with_soles(profile, qpos), human=h)
    report["ik_seconds"] = ik_s
    report["ik_frames_per_s"] = motion.num_frames / max(ik_s, 1e-9)
    report["ground_shift_m"] = shift
    if stats is not None:
        stats.update(st, ik_seconds=ik_s)
    return motion, report


def ground_shift_m(profile, config: RetargetConfig, targets, qpos: np.ndarray) -> float:
    """The world-z shift (m) that puts the lowest sole point over the stance frames at ``robot_sole_clearance_m``.

    Only stance frames where the foot tracks its target (|Δz| < 3 cm) count: a pose the robot cannot reach (a
    kneel, a deep squat) must not lift the whole clip. Without such frames all stance frames count, without stance
    every frame's lower foot."""
    from wmlabel.retarget.quality import FEET, replay_with_soles, sole_lowest_z_m

    solved = replay_with_soles(profile, qpos)
    fpos = solved.body_pos([profile.feet[s].body for s in FEET])
    lows = sole_lowest_z_m(profile, solved)
    fb = [next(i for i, b in enumerate(config.bodies) if b.frame == f"{s}_foot") for s in FEET]
    tracking = np.abs(fpos[..., 2] - targets.pos[:, fb, 2]) < 0.03
    st_mask = targets.stance & tracking
    if not st_mask.any():
        st_mask = targets.stance
    ref = lows[st_mask] if st_mask.any() else lows.min(axis=1)
    return -(float(ref.min()) - config.robot_sole_clearance_m)
