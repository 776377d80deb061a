"""Angles between orientations, the one definition used by rewards, terminations' metrics and evaluation."""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot


def quat_angle_rad(q_wxyz: np.ndarray, ref_wxyz: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad, in [0, π]) of the relative rotation θ ⊖ θ̂ = q̂⁻¹ ⊗ q, sign-invariant.

    Written 2·atan2(‖v‖, |w|) of the relative quaternion (w, v), which stays accurate near 0 where
    2·acos(|⟨q, q̂⟩|) loses half its digits; inputs need not be normalised."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    r = np.asarray(ref_wxyz, dtype=np.float64)
    rel = rot.quat_mul(rot.quat_conj(r), q)
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angle wrapped to [−π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi
