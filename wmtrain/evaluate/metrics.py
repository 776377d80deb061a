"""Tracking metrics of the paper's Table I, with units (reference README §6).

All are means over the trial's control steps (and over joints or bodies where per-joint):

| metric | definition | unit |
|---|---|---|
| E_mpjpe | mean over steps and bodies of ‖p_b − p̂_b‖₂, global body positions | m |
| E_mpjae | mean over steps and joints of \\|q_j − q̂_j\\| | rad |
| E_mpjve | mean over steps and joints of \\|q̇_j − q̂̇_j\\| | rad/s |
| E_root,p | mean over steps of ‖p_root − p̂_root‖₂ | m |
| E_root,r | mean over steps of the geodesic angle between root orientations (``env.angles.quat_angle_rad``) | rad |
| E_root,v | mean over steps of ‖v_root − v̂_root‖₂, world linear velocity | m/s |
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmtrain.env.angles import quat_angle_rad
from wmtrain.evaluate.rollout import Rollout

METRIC_UNITS = {
    "E_mpjpe": "m",
    "E_mpjae": "rad",
    "E_mpjve": "rad/s",
    "E_root_p": "m",
    "E_root_r": "rad",
    "E_root_v": "m/s",
}


@dataclass
class TrackingErrors:
    E_mpjpe: float
    E_mpjae: float
    E_mpjve: float
    E_root_p: float
    E_root_r: float
    E_root_v: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def tracking_errors(r: Rollout) -> TrackingErrors:
    return TrackingErrors(
        E_mpjpe=float(np.mean(np.linalg.norm(r.body_pos_m - r.ref_body_pos_m, axis=-1))),
        E_mpjae=float(np.mean(np.abs(r.dof_pos_rad - r.ref_dof_pos_rad))),
        E_mpjve=float(np.mean(np.abs(r.dof_vel_rad_s - r.ref_dof_vel_rad_s))),
        E_root_p=float(np.mean(np.linalg.norm(r.root_pos_m - r.ref_root_pos_m, axis=-1))),
        E_root_r=float(np.mean(quat_angle_rad(r.root_quat_wxyz, r.ref_root_quat_wxyz))),
        E_root_v=float(np.mean(np.linalg.norm(r.root_lin_vel_m_s - r.ref_root_lin_vel_m_s, axis=-1))),
    )
