"""Retarget quality metrics (definitions in docs/retarget.md). Every figure names its unit."""

from __future__ import annotations

import mujoco
import numpy as np


def robot_body_poses(profile, qpos: np.ndarray, body_names) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, B, 3) and rotation matrices (T, B, 3, 3) of the named bodies."""
    m = profile.model
    d = mujoco.MjData(m)
    ids = [m.body(b).id for b in body_names]
    T = len(qpos)
    pos = np.zeros((T, len(ids), 3))
    mat = np.zeros((T, len(ids), 3, 3))
    for t in range(T):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        pos[t] = d.xpos[ids]
        mat[t] = d.xmat[ids].reshape(-1, 3, 3)
    return pos, mat


def sole_points_local(profile) -> dict[str, tuple[np.ndarray, float]]:
    """Per foot: the sole capsules' end points (n, 3) in the foot body frame and the capsule radius."""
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


def sole_lowest_z(foot_pos: np.ndarray, foot_mat: np.ndarray, local_pts: np.ndarray, radius: float) -> np.ndarray:
    """(T,) lowest sole point height (m) of one foot: min over capsule end points of z − radius."""
    z = foot_pos[:, None, 2] + np.einsum("tj,nj->tn", foot_mat[:, 2, :], local_pts)
    return z.min(axis=1) - radius


def smoothness_report(profile, motion, feet_pos, human=None) -> dict:
    """The smoothness and contact figures (definitions in :mod:`wmlabel.retarget.metrics`): jitter,
    flips, ankle skate per foot, root speed max; with ``human``, the human's own ankle skate and
    pelvis speed max from its keypoints, at the same rate."""
    from wmlabel.retarget import metrics as mt

    acc = mt.second_difference(motion.dof_pos_rad)
    flips = mt.flip_frames(motion.dof_pos_rad)
    out = {
        "jitter_rad_frame2": mt.jitter_rad_frame2(motion.dof_pos_rad),
        "flips": int(flips.sum()),
        "flip_frames": np.flatnonzero(flips).tolist(),
        "jitter_per_frame_rad_frame2": [round(float(x), 5) for x in acc.max(axis=1)],
        "ankle_skate_m_s": {
            s: mt.ground_skate_m_s(feet_pos[:, k], motion.fps) for k, s in enumerate(("left", "right"))
        },
        "root_speed_max_m_s": mt.root_speed_max_m_s(motion.root_pos_m, motion.fps),
    }
    if human is not None:
        hf = mt.human_figures(human)
        out["human_ankle_skate_m_s"] = hf["ankle_skate_m_s"]
        out["human_pelvis_speed_max_m_s"] = hf["pelvis_speed_max_m_s"]
    return out


def quality_report(
    profile, config, motion, targets, qpos: np.ndarray, feet_pos, feet_mat, sole_local, human=None
) -> dict:
    """The per-clip quality report (JSON-ready). ``feet_pos`` / ``feet_mat``: the left and right foot
    bodies' world poses (T, 2, …); ``human``: the (resampled) human clip, for its own figures."""
    fps = motion.fps
    names = [b.body for b in config.bodies]
    pw = np.array([b.w2[0] > 0 for b in config.bodies])
    pos, _ = robot_body_poses(profile, qpos, names)
    err = np.linalg.norm(pos - targets.pos, axis=-1)[:, pw]  # (T, Bp)
    per_frame = err.mean(axis=1)
    dof = motion.dof_pos_rad
    lo, hi = profile.joint_limits_rad[:, 0], profile.joint_limits_rad[:, 1]
    lim_viol = int(np.sum((dof < lo - 1e-6) | (dof > hi + 1e-6)))
    vel = np.diff(dof, axis=0) * fps
    vel_viol = int(np.sum(np.abs(vel) > profile.velocity_limit_rad_s * (1 + 1e-6)))
    jerk = np.abs(np.diff(dof, n=3, axis=0)) * fps**3 if len(dof) > 3 else np.zeros((1, dof.shape[1]))
    accel_frame = np.abs(np.diff(dof, n=2, axis=0)) if len(dof) > 2 else np.zeros((1, dof.shape[1]))
    skate, pen, pen_frac = {}, 0.0, 0.0
    lowest_all = []
    for k, side in enumerate(("left", "right")):
        pts, r = sole_local[side]
        low = sole_lowest_z(feet_pos[:, k], feet_mat[:, k], pts, r)
        lowest_all.append(low)
        st = targets.stance[:, k]
        v = (
            np.linalg.norm(np.gradient(feet_pos[:, k, :2], 1.0 / fps, axis=0), axis=-1)
            if len(qpos) > 1
            else np.zeros(len(qpos))
        )
        skate[side] = float(v[st].mean()) if st.any() else 0.0
    # the human's own skate, scaled to the robot: speed of the stance-foot targets
    fb = [next(i for i, b in enumerate(config.bodies) if b.frame == f"{s}_foot") for s in ("left", "right")]
    human_skate = {}
    for k, side in enumerate(("left", "right")):
        st = targets.stance[:, k]
        v = (
            np.linalg.norm(np.gradient(targets.pos[:, fb[k], :2], 1.0 / fps, axis=0), axis=-1)
            if len(qpos) > 1
            else np.zeros(len(qpos))
        )
        human_skate[side] = float(v[st].mean()) if st.any() else 0.0
    tilt = np.degrees(np.arccos(np.clip(feet_mat[:, :, 2, 2], -1.0, 1.0)))  # foot z axis vs world up
    stance_tilt = tilt[targets.stance]
    lowest = np.min(np.stack(lowest_all, 1), axis=1)
    pen = float(max(0.0, -lowest.min()))
    pen_frac = float(np.mean(lowest < -0.01))
    stance_any = targets.stance.any(axis=1)
    stance_low = np.stack(lowest_all, 1)[targets.stance]
    return {
        "clip_id": motion.clip_id,
        "robot": profile.name,
        "fps": float(fps),
        "num_frames": int(motion.num_frames),
        "keypoint_bodies": [n for n, p in zip(names, pw) if p],
        "keypoint_error_mean_m": float(err.mean()),
        "keypoint_error_max_m": float(err.max()),
        "keypoint_error_per_body_mean_m": {
            n: float(e) for n, e in zip([n for n, p in zip(names, pw) if p], err.mean(axis=0))
        },
        "keypoint_error_per_frame_m": [round(float(x), 5) for x in per_frame],
        "foot_skate_m_s": skate,
        "foot_skate_mean_m_s": float(np.mean(list(skate.values()))),
        "human_foot_skate_m_s": human_skate,
        "ground_penetration_max_m": pen,
        "ground_penetration_frames_over_1cm_frac": pen_frac,
        "stance_sole_height_mean_m": float(stance_low.mean()) if stance_low.size else None,
        "stance_sole_height_max_m": float(stance_low.max()) if stance_low.size else None,
        "stance_sole_tilt_mean_deg": float(stance_tilt.mean()) if stance_tilt.size else None,
        "stance_sole_tilt_max_deg": float(stance_tilt.max()) if stance_tilt.size else None,
        "stance_frames_frac": float(stance_any.mean()),
        "joint_limit_violations": lim_viol,
        "velocity_limit_violations": vel_viol,
        "mean_jerk_rad_s3": float(jerk.mean()),
        "mean_jitter_rad_frame2": float(accel_frame.mean()),
        "sole_under_floor_1cm_frac": pen_frac,
    } | smoothness_report(profile, motion, feet_pos, human)
