"""A lean condition on the ONE trained reference: the free leg's raise set to the condition's height.

The paper tests a lean "at raised heights of 0.1 m, 0.2 m and 0.3 m" of the non-weight-bearing leg. A policy is
trained on one lean clip (one raise); to meet the other raises with that same reference, only its free leg is
changed: the deviations of the free leg's hip pitch, knee and ankle pitch from their first-frame values are scaled
by one factor s, solved by bisection with the forward kinematics so that the free ankle's peak rise above its
starting height is the condition's ``raise_m`` (the demo's raise is this same hip / knee / ankle flexion). The root,
the support leg, the trunk, the arms, the timing and the wall stay the trained clip's; body positions are
recomputed by forward kinematics, joint velocities of the edited joints scale with s.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from wmlabel.errors import InputError
from wmtrain.evaluate.success import free_leg_side_of

FREE_LEG_JOINTS = ("{side}_hip_pitch", "{side}_knee", "{side}_ankle_pitch")
RAISE_TOL_M = 0.002  # the solved peak rise is within this of the asked one


def _body_positions(profile, ref, dof: np.ndarray) -> np.ndarray:
    model = profile.model
    data = mujoco.MjData(model)
    qpos = profile.qpos_from(ref.root_pos_m, ref.root_quat_wxyz, dof)
    out = np.empty_like(ref.body_pos_m)
    ids = [model.body(n).id for n in ref.body_names]
    for k in range(len(qpos)):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        out[k] = data.xpos[ids]
    return out


def _peak_rise(body_pos_m: np.ndarray, b: int) -> float:
    z = body_pos_m[:, b, 2]
    return float(z.max() - z[0])


def lean_raise_reference(ref, raise_m: float, profile):
    """``ref`` (a lean reference) with its free leg's peak ankle rise set to ``raise_m`` (m); see the module."""
    side = free_leg_side_of(ref.body_names, ref.body_pos_m)
    ankle = ref.body_names.index(f"{side}_ankle_roll_link")
    try:
        J = [ref.joint_names.index(j.format(side=side)) for j in FREE_LEG_JOINTS]
    except ValueError as e:
        raise InputError(f"clip '{ref.clip_id}': no free-leg joint to raise ({e})") from e
    base = ref.dof_pos_rad[0, J]
    dev = ref.dof_pos_rad[:, J] - base

    def edited(s: float):
        dof = ref.dof_pos_rad.copy()
        dof[:, J] = base + s * dev
        return dof, _body_positions(profile, ref, dof)

    if abs(_peak_rise(ref.body_pos_m, ankle) - raise_m) <= RAISE_TOL_M:
        return ref
    lo, hi = 0.0, 3.0
    if _peak_rise(edited(hi)[1], ankle) < raise_m:
        raise InputError(f"clip '{ref.clip_id}': its free leg cannot be raised {raise_m} m by scaling its flexion")
    for _ in range(40):
        s = 0.5 * (lo + hi)
        dof, body = edited(s)
        rise = _peak_rise(body, ankle)
        if abs(rise - raise_m) <= RAISE_TOL_M:
            break
        lo, hi = (s, hi) if rise < raise_m else (lo, s)
    vel = ref.dof_vel_rad_s.copy()
    vel[:, J] *= s
    return dataclasses.replace(ref, dof_pos_rad=dof, dof_vel_rad_s=vel, body_pos_m=body)
