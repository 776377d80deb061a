"""Observations: the paper's actor observation and the critic's privileged additions.

Actor frame (one control step), in this order (sizes for K joints; K = 23 on the default profile):

    q (K) · q̇ (K) · ω_root (3) · g (3) · a_{t−1} (K) · q^r (K) · q̇^r (K) · h (32)

followed by the n previous frames o_{t−n..t−1} (oldest first). Frames: ω_root and g are in the root
(pelvis) frame; q, q^r in rad (absolute, profile order), velocities in rad/s; h in metres is the
root's height above the terrain at each sample point. The critic group ``privileged`` holds
v_root (3, root frame, m/s) · μ (1, ground friction) · f (3, external push force, world, N), and with
``EnvConfig.privileged_domain`` the episode's randomised parameters after them (:func:`domain_terms`).
See ``docs/env.md`` for the table with offsets.
"""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot

NUM_HEIGHT_SAMPLES = 32


def actor_terms(num_dof: int) -> list[tuple[str, int]]:
    """(name, size) of each term of one actor frame, in order."""
    return [
        ("dof_pos", num_dof),
        ("dof_vel", num_dof),
        ("root_ang_vel", 3),
        ("projected_gravity", 3),
        ("prev_action", num_dof),
        ("ref_dof_pos", num_dof),
        ("ref_dof_vel", num_dof),
        ("terrain_height", NUM_HEIGHT_SAMPLES),
    ]


PRIVILEGED_TERMS = [("root_lin_vel", 3), ("friction", 1), ("external_force", 3)]


def layout(terms: list[tuple[str, int]]) -> list[tuple[str, int, int]]:
    """(name, offset, size) rows."""
    out, off = [], 0
    for name, size in terms:
        out.append((name, off, size))
        off += size
    return out


def actor_frame_size(num_dof: int) -> int:
    return sum(s for _, s in actor_terms(num_dof))


def actor_size(num_dof: int, history_steps: int) -> int:
    return actor_frame_size(num_dof) * (1 + history_steps)


def projected_gravity(root_quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction (0, 0, −1) expressed in the root frame: R^T · (0, 0, −1)."""
    return rot.quat_rotate(rot.quat_conj(root_quat_wxyz), np.array([0.0, 0.0, -1.0]))


def height_sample_offsets(side_m: float = 0.5) -> np.ndarray:
    """(32, 2) sample points in the heading frame: a 6 × 6 grid over a side_m square, corners dropped.

    The paper: "32 points within a region of 0.5×0.5 meters from the robot's base position". 32 is not a
    square; the 6 × 6 grid less its 4 corners keeps the pattern symmetric about the base.
    """
    ticks = np.linspace(-side_m / 2, side_m / 2, 6)
    pts = np.array([(x, y) for x in ticks for y in ticks])
    corner = (np.abs(pts[:, 0]) == ticks[-1]) & (np.abs(pts[:, 1]) == ticks[-1])
    out = pts[~corner]
    assert len(out) == NUM_HEIGHT_SAMPLES
    return out


def height_sample_points(root_pos_m: np.ndarray, root_quat_wxyz: np.ndarray, offsets_xy_m: np.ndarray) -> np.ndarray:
    """(N, 32, 2) world xy of the samples: offsets rotated by the root's heading (yaw), around the base."""
    yaw = rot.yaw_of(root_quat_wxyz)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x = c * offsets_xy_m[None, :, 0] - s * offsets_xy_m[None, :, 1]
    y = s * offsets_xy_m[None, :, 0] + c * offsets_xy_m[None, :, 1]
    return np.stack([x, y], axis=-1) + root_pos_m[:, None, :2]


def terrain_heights(root_pos_m: np.ndarray, terrain_z_m: np.ndarray, max_m: float) -> np.ndarray:
    """h: the root's height above the terrain at each sample, clipped to [−max_m, max_m] (no hit reads max_m)."""
    h = root_pos_m[:, 2:3] - terrain_z_m  # terrain -inf (no hit) -> +inf -> max_m
    return np.clip(np.nan_to_num(h, nan=max_m, posinf=max_m, neginf=-max_m), -max_m, max_m)


def actor_frame(
    dof_pos, dof_vel, root_ang_vel_body, proj_gravity, prev_action, ref_dof_pos, ref_dof_vel, heights
) -> np.ndarray:
    """One (N, frame) actor frame, terms in :func:`actor_terms` order."""
    return np.concatenate(
        [dof_pos, dof_vel, root_ang_vel_body, proj_gravity, prev_action, ref_dof_pos, ref_dof_vel, heights], axis=1
    )


def privileged(root_lin_vel_body, friction, external_force) -> np.ndarray:
    return np.concatenate([root_lin_vel_body, np.asarray(friction).reshape(-1, 1), external_force], axis=1)


def domain_terms(num_dof: int, num_com_bodies: int) -> list[tuple[str, int]]:
    """(name, size) of the critic's optional randomised parameters (``EnvConfig.privileged_domain``), appended to
    ``privileged``: total-mass scale, CoM offsets (m), motor strength, Kp and Kd scales (profile order), delay (s)."""
    return [("mass_scale_total", 1), ("com_offset", 3 * num_com_bodies), ("motor_strength", num_dof),
            ("kp_scale", num_dof), ("kd_scale", num_dof), ("action_delay", 1)]


def domain_privileged(domain, body_mass_kg: np.ndarray, sim_dt_s: float) -> np.ndarray:
    """(N, Σ sizes of :func:`domain_terms`) from a ``DomainParams``; the mass scale is the whole robot's."""
    total = (domain.mass_scale @ body_mass_kg) / body_mass_kg.sum()
    n = len(total)
    return np.concatenate([total[:, None], domain.com_offset_m.reshape(n, -1), domain.motor_strength,
                           domain.kp_scale, domain.kd_scale, domain.delay_steps[:, None] * sim_dt_s], axis=1)


def stack_history(frame: np.ndarray, history: np.ndarray) -> np.ndarray:
    """[o_t, o_{t−n}, ..., o_{t−1}]: current frame first, then the history oldest first. history: (N, n, F)."""
    return np.concatenate([frame, history.reshape(len(frame), -1)], axis=1)
