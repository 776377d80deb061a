"""Episode ends: tracking falls (BeyondMimic's thresholds, README §7), broken physics, the clip's end; the contact
distance of falls judged by the robot."""

from __future__ import annotations

import numpy as np

# A MuJoCo contact closer than this (m) counts as touching (falls judged by the robot, contact sets of trials).
CONTACT_DISTANCE_M = 0.005


def root_height_error(root_z_m: np.ndarray, ref_root_z_m: np.ndarray, threshold_m: float) -> np.ndarray:
    """|z_root − z_ref| > threshold (the anchor-height test)."""
    return np.abs(root_z_m - ref_root_z_m) > threshold_m


def tilt_error(proj_gravity: np.ndarray, ref_proj_gravity: np.ndarray, threshold_rad: float) -> np.ndarray:
    """Angle between the robot's and the reference's gravity directions (root frame) > threshold.

    Yaw drift alone does not end an episode; falling over does."""
    cos = np.clip(np.sum(proj_gravity * ref_proj_gravity, axis=-1), -1.0, 1.0)
    return np.arccos(cos) > threshold_rad


def non_finite(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    return ~(np.all(np.isfinite(qpos), axis=1) & np.all(np.isfinite(qvel), axis=1))


def clip_end(ref_step: np.ndarray, num_ref_steps: int) -> np.ndarray:
    """The reference has no next frame: a time-out (truncation), not a failure."""
    return ref_step >= num_ref_steps - 1
