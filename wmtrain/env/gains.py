"""PD gain sets of the tracking environment and the action scale that goes with each.

* ``"asap"`` — the G1 23-DOF stack of ASAP and PBHC (the lineage whose rewards the paper adopts; reference
  README §1): Kp hip 100, knee 150, ankle 40, waist 400, shoulder pitch/roll 100, shoulder yaw 50,
  elbow 50 N m/rad; Kd 2, knee 4, waist 5, else 2 N m s/rad; a flat action scale of 0.25 rad.
* ``"beyondmimic"`` — the profile's gains (README §1: Kp = armature·(2π·10 Hz)², damping ratio 2) with
  BeyondMimic's action scale 0.25 · effort_j / Kp_j (a unit action asks for a quarter of the motor's effort).

Joints are matched by name keyword, so the table covers the 29-DOF profile's wrists too (elbow values).
"""

from __future__ import annotations

import numpy as np

from wmlabel.errors import InputError

# (keyword in the joint name, Kp N m/rad, Kd N m s/rad); the first matching keyword wins.
ASAP_GAINS: tuple[tuple[str, float, float], ...] = (
    ("hip", 100.0, 2.0),
    ("knee", 150.0, 4.0),
    ("ankle", 40.0, 2.0),
    ("waist", 400.0, 5.0),
    ("shoulder_pitch", 100.0, 2.0),
    ("shoulder_roll", 100.0, 2.0),
    ("shoulder_yaw", 50.0, 2.0),
    ("elbow", 50.0, 2.0),
    ("wrist", 50.0, 2.0),
)


def asap_gains(joint_names) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Kd) of ASAP's table for ``joint_names`` (profile order)."""
    kp, kd = [], []
    for n in joint_names:
        row = next((r for r in ASAP_GAINS if r[0] in n), None)
        if row is None:
            raise InputError(f"gain set 'asap' has no gains for joint '{n}'")
        kp.append(row[1])
        kd.append(row[2])
    return np.array(kp), np.array(kd)


def gain_set(name: str, profile, pd_gain_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(Kp (K,) N m/rad, Kd (K,) N m s/rad) of the named set; Kp × ``pd_gain_scale``, Kd × its square root."""
    if name == "asap":
        kp, kd = asap_gains(profile.joint_names)
    elif name == "beyondmimic":
        kp, kd = profile.kp_nm_rad.copy(), profile.kd_nm_s_rad.copy()
    else:
        raise InputError(f"unknown gain set '{name}' (asap, beyondmimic)")
    return kp * pd_gain_scale, kd * np.sqrt(pd_gain_scale)


def action_scale(
    name: str, scale: float, effort_nm: np.ndarray, kp: np.ndarray, by_effort: bool | None = None
) -> np.ndarray:
    """Per-joint action scale (rad per unit action): flat ``scale`` for "asap", ``scale·effort/Kp`` for
    "beyondmimic"; ``by_effort`` True/False overrides the set's rule."""
    use_effort = (name == "beyondmimic") if by_effort is None else by_effort
    return scale * (effort_nm / kp if use_effort else np.ones_like(kp))
