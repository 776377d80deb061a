"""A robot clip in a recording: its collision geoms per frame coloured by label state, the CoM with P(t), and
the joint angles, heights, retarget jitter and keypoint errors as time series (world frame Z-up, metres)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from wmlabel.rotations import wxyz_to_xyzw
from wmlabel.viz.poses import STATE_COLORS_RGB, blend_colors, body_joint_index, body_states, robot_poses
from wmlabel.viz.rerun_base import (
    GREEN,
    GROUND_Z_M,
    LIGHT_GREY,
    ORANGE,
    RED,
    entity_path,
    joint_palette,
    log_series,
    log_state_lane,
    time_indexes,
)
from wmlabel.viz.rerun_labels import log_labels

COM_RGB = (30, 30, 30)


def log_robot_motion(
    rec: rr.RecordingStream,
    motion,
    profile,
    labels=None,
    prediction: np.ndarray | None = None,
    *,
    entity: str = "world/robot",
    keypoint_errors_m: dict[str, np.ndarray] | None = None,
    time_series: bool = True,
) -> None:
    """The robot's collision geoms per frame (MuJoCo forward kinematics), its CoM, joint angles.

    Bodies are coloured by ``labels.wm_target`` (blue active, red weightless, grey without labels);
    with no labels but a ``prediction`` (T, K) of relaxation levels, by the predicted level of the
    joint that moves each body (red 0 → blue 1). With labels, also logs :func:`log_labels`.
    """
    T, fps = motion.num_frames, motion.fps
    idx = time_indexes(np.arange(T), fps)
    poses = robot_poses(profile, motion)
    states = body_states(profile, labels.wm_target if labels is not None else None, T)
    levels = _predicted_body_levels(profile, prediction, T) if labels is None and prediction is not None else None
    _log_geoms(rec, entity, poses, states, levels, idx)
    com = labels.com_pos_m if labels is not None else poses.com_pos_m
    _log_com(rec, com, labels, fps)
    if time_series:
        _log_time_series(rec, motion, com, idx, keypoint_errors_m, prediction)
    if labels is not None:
        log_labels(rec, labels)


def _predicted_body_levels(profile, prediction: np.ndarray, T: int) -> np.ndarray:
    """(T, B) relaxation level of each body: the predicted level of the joint that moves it (the root: 1)."""
    bj = body_joint_index(profile)
    levels = np.ones((T, len(bj)))
    levels[:, 1:] = np.asarray(prediction)[:, bj[1:]]
    return levels


def _geom_colors(states: np.ndarray, body_ids: np.ndarray, levels: np.ndarray | None) -> np.ndarray:
    """(T*G, 3) RGB of each geom from the state code of its body (or a per-body predicted level)."""
    if levels is not None:
        return blend_colors(levels[:, body_ids]).reshape(-1, 3)
    return STATE_COLORS_RGB[states[:, body_ids]].reshape(-1, 3)


def _log_geoms(rec, entity: str, poses, states: np.ndarray, levels: np.ndarray | None, idx) -> None:
    """The capsules and spheres of the robot per frame: shapes static, poses and colours on the timelines."""
    T = len(states)
    body_names = poses.body_names
    caps = poses.capsules
    if caps.names:
        rec.log(
            f"{entity}/capsules",
            rr.Capsules3D.from_fields(
                lengths=2.0 * caps.half_length_m,
                radii=caps.radius_m,
                labels=[body_names[b] for b in caps.body_ids],
                show_labels=False,
                fill_mode="solid",
            ),
            static=True,
        )
        rec.send_columns(
            f"{entity}/capsules",
            indexes=idx,
            columns=rr.Capsules3D.columns(
                translations=caps.capsule_start_m().reshape(-1, 3),
                quaternions=wxyz_to_xyzw(caps.quat_wxyz.reshape(-1, 4)),
                colors=_geom_colors(states, caps.body_ids, levels),
            ).partition([len(caps.names)] * T),
        )
    sph = poses.spheres
    if sph.names:
        rec.log(
            f"{entity}/spheres",
            rr.Ellipsoids3D.from_fields(
                half_sizes=np.repeat(sph.radius_m[:, None], 3, axis=1),
                labels=[body_names[b] for b in sph.body_ids],
                show_labels=False,
                fill_mode="solid",
            ),
            static=True,
        )
        rec.send_columns(
            f"{entity}/spheres",
            indexes=idx,
            columns=rr.Ellipsoids3D.columns(
                centers=sph.pos_m.reshape(-1, 3), colors=_geom_colors(states, sph.body_ids, levels)
            ).partition([len(sph.names)] * T),
        )


def _log_time_series(rec, motion, com: np.ndarray, idx, keypoint_errors_m, prediction) -> None:
    """Joint angles, CoM and root heights, retarget jitter, keypoint errors and predicted levels over time."""
    pal = joint_palette(motion.joint_names)
    for k, name in enumerate(motion.joint_names):
        log_series(rec, entity_path("timeseries/dof_pos_rad", name), motion.dof_pos_rad[:, k], idx, name, pal[k])
    log_series(rec, "timeseries/com_height_m", com[:, 2], idx, "CoM height (m)", (90, 90, 90))
    log_series(rec, "timeseries/root_height_m", motion.root_pos_m[:, 2], idx, "root height (m)", (160, 160, 160))
    _log_jitter(rec, motion.dof_pos_rad, idx, motion.fps)
    for name, err in (keypoint_errors_m or {}).items():
        path = "timeseries/keypoint_error_m/" + "/".join(rr.escape_entity_path_part(p) for p in name.split("/"))
        log_series(rec, path, err, idx, name, None)
    if prediction is not None:
        for k, name in enumerate(motion.joint_names):
            entity = entity_path("timeseries/wm_pred", name)
            log_series(rec, entity, np.asarray(prediction)[:, k], idx, f"{name} (pred)", pal[k], width=1.0)


def _log_jitter(rec, dof_pos_rad: np.ndarray, idx, fps: float) -> None:
    """Per-frame jitter (the largest |q[t+1] − 2q[t] + q[t−1]| over the joints) with the flip threshold, and the
    lane marking the frames above it."""
    from wmlabel.retarget.metrics import FLIP_THRESHOLD_RAD, flip_frames, second_difference

    acc = second_difference(dof_pos_rad).max(axis=1, initial=0.0)
    log_series(
        rec,
        "timeseries/retarget_jitter/max_second_difference_rad",
        acc,
        idx,
        "max |2nd difference| (rad/frame²)",
        ORANGE,
    )
    log_series(
        rec,
        "timeseries/retarget_jitter/flip_threshold_rad",
        np.full(len(acc), FLIP_THRESHOLD_RAD),
        idx,
        "flip threshold",
        (150, 150, 150),
        width=1.0,
    )
    flips = flip_frames(dof_pos_rad)
    log_state_lane(
        rec,
        "quality/flips",
        ["flip" if f else "smooth" for f in flips],
        fps,
        {"flip": (f"flip (> {FLIP_THRESHOLD_RAD} rad/frame²)", RED), "smooth": ("smooth", LIGHT_GREY)},
    )


def _log_com(rec, com: np.ndarray, labels, fps: float) -> None:
    """CoM (red inside the weightless interval), its projection P(t) on the ground (green when P(t) ∈ S(t),
    orange when not; grey without labels), and the drop line between them."""
    T = len(com)
    idx = time_indexes(np.arange(T), fps)
    if labels is not None:
        inside = np.asarray(labels.com_in_support, dtype=bool)
        proj_rgb = np.where(inside[:, None], np.array(GREEN), np.array(ORANGE)).astype(np.uint8)
        wl = np.asarray(labels.weightless_interval, dtype=bool)
        com_labels = np.where(wl, "CoM · weightless interval", "CoM")
        com_rgb = np.where(wl[:, None], np.array(RED), np.array(COM_RGB)).astype(np.uint8)
    else:
        proj_rgb = np.tile(np.array((120, 120, 120), np.uint8), (T, 1))
        com_labels = np.full(T, "CoM")
        com_rgb = np.tile(np.array(COM_RGB, np.uint8), (T, 1))
    proj = com.copy()
    proj[:, 2] = GROUND_Z_M
    rec.log("world/com", rr.Points3D.from_fields(radii=[0.03], show_labels=True), static=True)
    rec.send_columns(
        "world/com", indexes=idx, columns=rr.Points3D.columns(positions=com, colors=com_rgb, labels=list(com_labels))
    )
    rec.log("world/com/projection", rr.Points3D.from_fields(radii=[0.025]), static=True)
    rec.send_columns("world/com/projection", indexes=idx, columns=rr.Points3D.columns(positions=proj, colors=proj_rgb))
    rec.log("world/com/drop", rr.LineStrips3D.from_fields(radii=[0.004], colors=[(90, 90, 90)]), static=True)
    rec.send_columns(
        "world/com/drop", indexes=idx, columns=rr.LineStrips3D.columns(strips=list(np.stack([com, proj], axis=1)))
    )
