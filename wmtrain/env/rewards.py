"""The paper's reward table ("Reward Terms for Training"), one named function per term.

Each function returns the unweighted term, shape (N,); :func:`compute_rewards` multiplies by the
weights of :class:`~wmtrain.env.config.RewardWeights` (and by the control period when
``scale_by_dt``, as legged_gym / HumanoidVerse do). Task terms use ‖·‖₂² or ‖·‖₂ inside the exponential
exactly as printed; the regularisers are squared norms Σ x², as ASAP (whose weights the table takes)
computes them — with plain norms the torque weight −1e−6 would be about 100× weaker than the paper's.
Hatted quantities are the reference's. Frames: positions and velocities world, metres, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmlabel import rotations as rot

from .angles import quat_angle_rad, wrap_angle
from .config import RewardConfig


@dataclass
class RewardState:
    """What the rewards need at one control step, arrays over N environments."""

    body_pos_m: np.ndarray  # (N, B, 3) keypoints
    ref_body_pos_m: np.ndarray  # (N, B, 3)
    root_quat_wxyz: np.ndarray  # (N, 4)
    ref_root_quat_wxyz: np.ndarray  # (N, 4)
    root_lin_vel_m_s: np.ndarray  # (N, 3) world
    ref_root_lin_vel_m_s: np.ndarray  # (N, 3) world
    dof_pos_rad: np.ndarray  # (N, K)
    ref_dof_pos_rad: np.ndarray  # (N, K)
    dof_vel_rad_s: np.ndarray  # (N, K)
    ref_dof_vel_rad_s: np.ndarray  # (N, K)
    dof_acc_rad_s2: np.ndarray  # (N, K)
    action: np.ndarray  # (N, K)
    prev_action: np.ndarray  # (N, K)
    torque_nm: np.ndarray  # (N, K)
    feet_quat_wxyz: np.ndarray  # (N, F, 4)
    terminated: np.ndarray  # (N,) bool (falls only, not time-outs)


def keypoint_position(s: RewardState, sigma: float = 0.1) -> np.ndarray:
    """exp(−0.1 ‖p_t − p̂_t‖₂²), p the stacked keypoint (body) positions."""
    return np.exp(-sigma * np.sum((s.body_pos_m - s.ref_body_pos_m) ** 2, axis=(1, 2)))


def root_rotation(s: RewardState, sigma: float = 1.0) -> np.ndarray:
    """exp(−1.0 ‖θ^root_t ⊖ θ̂^root_t‖)."""
    return np.exp(-sigma * quat_angle_rad(s.root_quat_wxyz, s.ref_root_quat_wxyz))


def root_velocity(s: RewardState, sigma: float = 1.0) -> np.ndarray:
    """exp(−1.0 ‖v^root_t − v̂^root_t‖₂) (linear velocity, world)."""
    return np.exp(-sigma * np.linalg.norm(s.root_lin_vel_m_s - s.ref_root_lin_vel_m_s, axis=1))


def joint_position(s: RewardState, mask: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """exp(−1.0 ‖d_t − d̂_t‖₂²) over the joints of ``mask`` (all but the feet)."""
    return np.exp(-sigma * np.sum(((s.dof_pos_rad - s.ref_dof_pos_rad) * mask) ** 2, axis=1))


def joint_velocity(s: RewardState, mask: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """exp(−1.0 ‖ḋ_t − ḋ̂_t‖₂²) over the joints of ``mask`` (all but the feet)."""
    return np.exp(-sigma * np.sum(((s.dof_vel_rad_s - s.ref_dof_vel_rad_s) * mask) ** 2, axis=1))


def termination(s: RewardState) -> np.ndarray:
    """1_termination (falls; a clip's end is not a termination)."""
    return s.terminated.astype(np.float64)


def joint_acceleration(s: RewardState) -> np.ndarray:
    """Σ_j q̈_j² (rad²/s⁴)."""
    return np.sum(s.dof_acc_rad_s2**2, axis=1)


def joint_velocity_penalty(s: RewardState) -> np.ndarray:
    """Σ_j q̇_j² (the regulariser; the table's second "joint velocity")."""
    return np.sum(s.dof_vel_rad_s**2, axis=1)


def action_rate(s: RewardState) -> np.ndarray:
    """Σ_j (a_t − a_{t−1})_j²."""
    return np.sum((s.action - s.prev_action) ** 2, axis=1)


def torque(s: RewardState) -> np.ndarray:
    """Σ_j τ_j² (N² m²)."""
    return np.sum(s.torque_nm**2, axis=1)


def feet_orientation(s: RewardState) -> np.ndarray:
    """‖g_xy‖₂ per foot, summed: gravity in each foot frame has no horizontal part when the sole is level."""
    g = rot.quat_rotate(rot.quat_conj(s.feet_quat_wxyz), np.array([0.0, 0.0, -1.0]))
    return np.sum(np.linalg.norm(g[..., :2], axis=-1), axis=1)


def feet_heading(s: RewardState) -> np.ndarray:
    """‖θ^feet_t − θ^root_t‖₂: the feet's yaw minus the root's (wrapped), norm over the feet."""
    d = wrap_angle(rot.yaw_of(s.feet_quat_wxyz) - rot.yaw_of(s.root_quat_wxyz)[:, None])
    return np.linalg.norm(d, axis=1)


TERMS = (
    "keypoint_position",
    "root_rotation",
    "root_velocity",
    "joint_position",
    "joint_velocity",
    "termination",
    "joint_acceleration",
    "joint_velocity_penalty",
    "action_rate",
    "torque",
    "feet_orientation",
    "feet_heading",
)


def raw_terms(s: RewardState, cfg: RewardConfig, non_feet_mask: np.ndarray) -> dict[str, np.ndarray]:
    """Every unweighted term, keyed like :class:`RewardWeights`."""
    return {
        "keypoint_position": keypoint_position(s, cfg.keypoint_sigma),
        "root_rotation": root_rotation(s, cfg.root_rotation_sigma),
        "root_velocity": root_velocity(s, cfg.root_velocity_sigma),
        "joint_position": joint_position(s, non_feet_mask, cfg.joint_position_sigma),
        "joint_velocity": joint_velocity(s, non_feet_mask, cfg.joint_velocity_sigma),
        "termination": termination(s),
        "joint_acceleration": joint_acceleration(s),
        "joint_velocity_penalty": joint_velocity_penalty(s),
        "action_rate": action_rate(s),
        "torque": torque(s),
        "feet_orientation": feet_orientation(s),
        "feet_heading": feet_heading(s),
    }


def compute_rewards(
    s: RewardState, cfg: RewardConfig, non_feet_mask: np.ndarray, dt_s: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward (N,) and each weighted term."""
    scale = dt_s if cfg.scale_by_dt else 1.0
    raw = raw_terms(s, cfg, non_feet_mask)
    weighted = {k: getattr(cfg.weights, k) * scale * v for k, v in raw.items()}
    total = np.sum(np.stack(list(weighted.values())), axis=0)
    return total, weighted
