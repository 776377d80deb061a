"""Smoothness and contact metrics of a motion (definitions in ``docs/retarget.md``).

All take plain arrays at the clip's own frame rate: joint angles (T, K) in rad, positions (T, …, 3)
in m, world Z-up. The same functions score the robot output and the human input, so the two compare.
"""

from __future__ import annotations

import numpy as np

#: a frame whose largest |second difference| over the joints exceeds this is a flip (rad)
FLIP_THRESHOLD_RAD = 0.3
#: a foot counts as on the ground within this height of its lowest point in the clip (m)
GROUND_BAND_M = 0.02


def second_difference(dof_pos_rad: np.ndarray) -> np.ndarray:
    """(T, K) |q[t+1] − 2 q[t] + q[t−1]| (rad/frame²), zero at the first and last frame."""
    q = np.asarray(dof_pos_rad, dtype=np.float64)
    out = np.zeros_like(q)
    if len(q) > 2:
        out[1:-1] = np.abs(q[2:] - 2.0 * q[1:-1] + q[:-2])
    return out


def jitter_rad_frame2(dof_pos_rad: np.ndarray) -> float:
    """Mean over the inner frames and every joint of |q[t+1] − 2 q[t] + q[t−1]| (rad/frame²)."""
    a = second_difference(dof_pos_rad)[1:-1]
    return float(a.mean()) if a.size else 0.0


def flip_frames(dof_pos_rad: np.ndarray, threshold_rad: float = FLIP_THRESHOLD_RAD) -> np.ndarray:
    """(T,) bool: frames whose largest |second difference| over the joints exceeds ``threshold_rad``."""
    return second_difference(dof_pos_rad).max(axis=1, initial=0.0) > threshold_rad


def ground_skate_m_s(pos_m: np.ndarray, fps: float, band_m: float = GROUND_BAND_M) -> float:
    """Mean horizontal speed (m/s) of one body (T, 3) over the frames where its height is within
    ``band_m`` of its lowest in the clip; the speed of frame t is |p_xy[t] − p_xy[t−1]|·fps (t ≥ 1)."""
    p = np.asarray(pos_m, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    low = p[1:, 2] <= p[:, 2].min() + band_m
    v = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=-1) * fps
    return float(v[low].mean()) if low.any() else 0.0


def root_speed_max_m_s(root_pos_m: np.ndarray, fps: float) -> float:
    """max over t of |root_pos[t] − root_pos[t−1]|·fps (m/s)."""
    p = np.asarray(root_pos_m, dtype=np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=-1).max() * fps) if len(p) > 1 else 0.0


def human_figures(human) -> dict:
    """The human's own figures from its keypoints: ankle skate per foot (same definition as the
    robot's ankle_roll_link) and the pelvis' maximum speed."""
    names = list(human.joint_names)
    P = human.joint_pos_m
    return {
        "ankle_skate_m_s": {s: ground_skate_m_s(P[:, names.index(f"{s}_ankle")], human.fps) for s in ("left", "right")},
        "pelvis_speed_max_m_s": root_speed_max_m_s(P[:, names.index("pelvis")], human.fps),
    }
