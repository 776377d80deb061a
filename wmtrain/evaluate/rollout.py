"""What a simulated trial leaves behind: per-control-step robot state, its reference, and contacts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Rollout:
    """One trial, sampled at the control rate. World frame Z-up, metres, radians, seconds, wxyz.

    Arrays are (T, ...) with T control steps; ``ref_*`` hold the reference motion at the same times.
    ``torso_quat_wxyz`` is ``torso_link``'s world orientation (what the sit rule's upright test reads; None where
    a rollout was made without it). ``contacts[t]`` is the set of (robot body, scene element) pairs touching at
    step t, where the scene element is a box name or ``"ground"``.
    """

    dt_s: float
    root_pos_m: np.ndarray  # (T, 3)
    root_quat_wxyz: np.ndarray  # (T, 4)
    root_lin_vel_m_s: np.ndarray  # (T, 3) world frame
    dof_pos_rad: np.ndarray  # (T, K)
    dof_vel_rad_s: np.ndarray  # (T, K)
    body_pos_m: np.ndarray  # (T, B, 3)
    ref_root_pos_m: np.ndarray
    ref_root_quat_wxyz: np.ndarray
    ref_root_lin_vel_m_s: np.ndarray
    ref_dof_pos_rad: np.ndarray
    ref_dof_vel_rad_s: np.ndarray
    ref_body_pos_m: np.ndarray
    contacts: list[set[tuple[str, str]]] = field(default_factory=list)
    fell: bool = False
    body_names: list[str] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    torso_quat_wxyz: np.ndarray | None = None  # (T, 4) torso_link -> world

    @property
    def num_steps(self) -> int:
        return len(self.root_pos_m)
