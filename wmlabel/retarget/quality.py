"""Retarget quality metrics (definitions in docs/retarget.md). Every figure names its unit.

Robot poses come from one forward-kinematics replay of the solved ``qpos`` (:func:`wmlabel.robots.kinematics.replay`,
world frame, Z-up, metres) whose geoms include the sole capsules (:func:`replay_with_soles`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from wmlabel.retarget import metrics as mt
from wmlabel.robots import kinematics as kin

FEET = ("left", "right")
#: body groups of the keypoint error, by the human (SMPL-named) joint a body tracks
BODY_GROUPS = {
    "legs": ("pelvis", "hip", "knee", "ankle", "foot"),
    "arms": ("collar", "shoulder", "elbow", "wrist", "hand"),
}


def body_group(human_joint: str) -> str | None:
    """``legs`` (pelvis, hips, knees, ankles, feet), ``arms`` (collars, shoulders, elbows, wrists, hands) or None."""
    return next((g for g, parts in BODY_GROUPS.items() if any(p in human_joint for p in parts)), None)


def keypoint_error_per_group_m(config, err_m: np.ndarray) -> dict[str, float]:
    """Mean keypoint error (m) per body group; ``err_m``: (T, Bp) errors of the bodies with a stage-2 position
    weight, in body-map order."""
    humans = [b.human for b in config.bodies if b.w2[0] > 0]
    out = {}
    for g in BODY_GROUPS:
        cols = [k for k, h in enumerate(humans) if body_group(h) == g]
        if cols:
            out[g] = float(err_m[:, cols].mean())
    return out


def replay_with_soles(profile, qpos: np.ndarray) -> kin.Replay:
    """Forward kinematics of ``qpos`` (T, nq) on ``profile.model`` keeping the sole capsule poses."""
    ids = [g for side in FEET for g in kin.sole_geom_ids(profile)[side]]
    return kin.replay(profile.model, qpos, geoms=ids)


def sole_lowest_z_m(profile, rep: kin.Replay) -> np.ndarray:
    """(T, 2) lowest sole surface height (m, world z) of the left and right foot: min over the sole capsules'
    end points of z − radius, from a replay of :func:`replay_with_soles`."""
    soles = kin.sole_points(profile, rep)
    return np.stack([(soles[s][0][..., 2] - soles[s][1]).min(axis=1) for s in FEET], axis=1)


def sole_points_local(profile) -> dict[str, tuple[np.ndarray, float]]:
    """Per foot: the sole capsules' end points (n, 3) in the foot body frame and the capsule radius (a model
    constant: the IK's floor rows and the swing-foot targets pose them with the foot's own rotation)."""
    m = profile.model
    out = {}
    for side, spec in profile.feet.items():
        pts, radius = [], 0.0
        for g in spec.sole_geoms:
            gid = m.geom(g).id
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, m.geom_quat[gid])
            half = m.geom_size[gid][1]
            axis = R.reshape(3, 3)[:, 2]
            c = m.geom_pos[gid]
            pts += [c + axis * half, c - axis * half]
            radius = max(radius, float(m.geom_size[gid][0]))
        out[side] = (np.array(pts), radius)
    return out


def smoothness_report(profile, motion, feet_pos, human=None) -> dict:
    """The smoothness and contact figures (definitions in :mod:`wmlabel.retarget.metrics`): jitter,
    flips, ankle skate per foot, root speed max; with ``human``, the human's own ankle skate and
    pelvis speed max from its keypoints, at the same rate."""
    acc = mt.second_difference(motion.dof_pos_rad)
    flips = mt.flip_frames(motion.dof_pos_rad)
    out = {
        "jitter_rad_frame2": mt.jitter_rad_frame2(motion.dof_pos_rad),
        "flips": int(flips.sum()),
        "flip_frames": np.flatnonzero(flips).tolist(),
        "jitter_per_frame_rad_frame2": [round(float(x), 5) for x in acc.max(axis=1)],
        "ankle_skate_m_s": {s: mt.ground_skate_m_s(feet_pos[:, k], motion.fps) for k, s in enumerate(FEET)},
        "root_speed_max_m_s": mt.root_speed_max_m_s(motion.root_pos_m, motion.fps),
    }
    if human is not None:
        hf = mt.human_figures(human)
        out["human_ankle_skate_m_s"] = hf["ankle_skate_m_s"]
        out["human_pelvis_speed_max_m_s"] = hf["pelvis_speed_max_m_s"]
    return out


def _stance_speed_m_s(xy: np.ndarray, stance: np.ndarray, fps: float) -> float:
    """Mean horizontal speed (m/s) of a (T, 2) track over its stance frames (central differences); 0 without."""
    if len(xy) < 2 or not stance.any():
        return 0.0
    return float(np.linalg.norm(np.gradient(xy, 1.0 / fps, axis=0), axis=-1)[stance].mean())


def quality_report(profile, config, motion, targets, rep: kin.Replay, human=None) -> dict:
    """The per-clip quality report (JSON-ready). ``rep``: the replay of the output motion's ``qpos`` with its sole
    capsules (:func:`replay_with_soles`); ``human``: the (resampled) human clip, for its own figures."""
    fps = motion.fps
    names = [b.body for b in config.bodies]
    pw = np.array([b.w2[0] > 0 for b in config.bodies])
    kp_names = [n for n, p in zip(names, pw) if p]
    err = np.linalg.norm(rep.body_pos(names) - targets.pos, axis=-1)[:, pw]  # (T, Bp)
    dof = motion.dof_pos_rad
    lo, hi = profile.joint_limits_rad[:, 0], profile.joint_limits_rad[:, 1]
    vel = np.diff(dof, axis=0) * fps
    jerk = np.abs(np.diff(dof, n=3, axis=0)) * fps**3 if len(dof) > 3 else np.zeros((1, dof.shape[1]))
    feet = [profile.feet[s].body for s in FEET]
    feet_pos, feet_mat = rep.body_pos(feet), rep.body_rotation(feet)
    # the human's own skate, scaled to the robot: speed of the stance-foot targets
    fb = [next(i for i, b in enumerate(config.bodies) if b.frame == f"{s}_foot") for s in FEET]
    skate = {s: _stance_speed_m_s(feet_pos[:, k, :2], targets.stance[:, k], fps) for k, s in enumerate(FEET)}
    human_skate = {
        s: _stance_speed_m_s(targets.pos[:, fb[k], :2], targets.stance[:, k], fps) for k, s in enumerate(FEET)
    }
    tilt = np.degrees(np.arccos(np.clip(feet_mat[:, :, 2, 2], -1.0, 1.0)))  # foot z axis vs world up
    stance_tilt = tilt[targets.stance]
    lowest_feet = sole_lowest_z_m(profile, rep)  # (T, 2)
    lowest = lowest_feet.min(axis=1)
    pen_frac = float(np.mean(lowest < -0.01))
    stance_low = lowest_feet[targets.stance]
    smooth = smoothness_report(profile, motion, feet_pos, human)
    return {
        "clip_id": motion.clip_id,
        "robot": profile.name,
        "fps": float(fps),
        "num_frames": int(motion.num_frames),
        "keypoint_bodies": kp_names,
        "keypoint_error_mean_m": float(err.mean()),
        "keypoint_error_max_m": float(err.max()),
        "keypoint_error_per_body_mean_m": {n: float(e) for n, e in zip(kp_names, err.mean(axis=0))},
        **{f"keypoint_error_{g}_mean_m": e for g, e in keypoint_error_per_group_m(config, err).items()},
        "keypoint_error_per_frame_m": [round(float(x), 5) for x in err.mean(axis=1)],
        "foot_skate_m_s": skate,
        "foot_skate_mean_m_s": float(np.mean(list(skate.values()))),
        "human_foot_skate_m_s": human_skate,
        "ground_penetration_max_m": float(max(0.0, -lowest.min())),
        "ground_penetration_frames_over_1cm_frac": pen_frac,
        "stance_sole_height_mean_m": float(stance_low.mean()) if stance_low.size else None,
        "stance_sole_height_max_m": float(stance_low.max()) if stance_low.size else None,
        "stance_sole_tilt_mean_deg": float(stance_tilt.mean()) if stance_tilt.size else None,
        "stance_sole_tilt_max_deg": float(stance_tilt.max()) if stance_tilt.size else None,
        "stance_frames_frac": float(targets.stance.any(axis=1).mean()),
        "joint_limit_violations": int(np.sum((dof < lo - 1e-6) | (dof > hi + 1e-6))),
        "velocity_limit_violations": int(np.sum(np.abs(vel) > profile.velocity_limit_rad_s * (1 + 1e-6))),
        "mean_jerk_rad_s3": float(jerk.mean()),
        # the older key of the same figure, kept so readers of earlier reports still find it
        "mean_jitter_rad_frame2": smooth["jitter_rad_frame2"],
        "sole_under_floor_1cm_frac": pen_frac,
    } | smooth
