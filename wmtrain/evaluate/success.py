"""Success criteria of the paper's Table II, written down exactly (see docs/evaluation.md).

The paper states them in words; these are the readings we implement:

- **no fall** (every task): the environment did not terminate for falling, and no body other than the feet
  touches the ground during the trial's evaluation window.
- **sit**: over the final ``final_window_s``, the pelvis touches a chair box in at least ``contact_fraction_min``
  of the steps (contact with the chair), the pelvis height is within ``posture_height_tol_m`` of the
  reference's and the torso is upright within ``upright_tol_rad`` (the sitting posture); and no fall.
- **lie**: over the final ``final_window_s``, the torso touches a bed box in at least ``contact_fraction_min`` of
  the steps (the motion was completed) and the joint-velocity RMS is below ``jitter_rms_max_rad_s`` (no abnormal
  oscillation or jitter); and no fall.
- **lean** (shoulder or elbow): from the first contact of the supporting body with a wall box to the end, that
  contact is held in at least ``lean_hold_fraction_min`` of the steps while the free leg swings and is pushed;
  and no fall.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmlabel.rotations import quat_rotate
from wmtrain.evaluate.rollout import Rollout

TASKS = ("sit", "lie", "lean-shoulder", "lean-elbow")
FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
LEAN_SUPPORT_BODY = {"lean-shoulder": ("left_shoulder_yaw_link", "torso_link"), "lean-elbow": ("left_elbow_link",)}


@dataclass
class SuccessCriteria:
    final_window_s: float = 1.0
    contact_fraction_min: float = 0.8
    posture_height_tol_m: float = 0.10
    upright_tol_rad: float = 0.7854  # 45°
    jitter_rms_max_rad_s: float = 0.5
    lean_hold_fraction_min: float = 0.9
    foot_bodies: tuple[str, ...] = FOOT_BODIES

    def to_dict(self) -> dict:
        return asdict(self)


def _final(r: Rollout, c: SuccessCriteria) -> int:
    return max(0, r.num_steps - max(1, int(round(c.final_window_s / r.dt_s))))


def fell(r: Rollout, c: SuccessCriteria) -> bool:
    """Terminated for falling, or a non-foot body touched the ground."""
    if r.fell:
        return True
    return any(e == "ground" and b not in c.foot_bodies for step in r.contacts for b, e in step)


def _elements_of_kind(r: Rollout, kind: str) -> set[str]:
    kinds = r.info.get("scene_kinds", {})  # box name -> kind
    return {name for name, k in kinds.items() if k == kind}


def _fraction_touching(
    r: Rollout, bodies: tuple[str, ...], elements: set[str], start: int, stop: int | None = None
) -> float:
    window = r.contacts[start:stop]
    if not window:
        return 0.0
    return sum(any(b in bodies and e in elements for b, e in step) for step in window) / len(window)


def torso_tilt_rad(root_quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle between the root's z axis and world up."""
    z = quat_rotate(root_quat_wxyz, np.array([0.0, 0.0, 1.0]))
    return np.arccos(np.clip(z[..., 2], -1.0, 1.0))


def success(task: str, r: Rollout, c: SuccessCriteria | None = None) -> tuple[bool, dict]:
    """Whether trial ``r`` of ``task`` succeeded, with the quantities the decision used."""
    c = c or SuccessCriteria()
    if task not in TASKS:
        raise ValueError(f"unknown task '{task}' (known: {', '.join(TASKS)})")
    start = _final(r, c)
    detail: dict = {"fell": fell(r, c)}
    if task == "sit":
        chair = _elements_of_kind(r, "chair")
        detail["pelvis_chair_fraction"] = _fraction_touching(r, ("pelvis",), chair, start)
        detail["pelvis_height_error_m"] = float(np.mean(np.abs(r.root_pos_m[start:, 2] - r.ref_root_pos_m[start:, 2])))
        detail["torso_tilt_rad"] = float(np.mean(torso_tilt_rad(r.root_quat_wxyz[start:])))
        ok = (
            detail["pelvis_chair_fraction"] >= c.contact_fraction_min
            and detail["pelvis_height_error_m"] <= c.posture_height_tol_m
            and detail["torso_tilt_rad"] <= c.upright_tol_rad
        )
    elif task == "lie":
        bed = _elements_of_kind(r, "bed")
        detail["torso_bed_fraction"] = _fraction_touching(r, ("torso_link",), bed, start)
        detail["joint_vel_rms_rad_s"] = float(np.sqrt(np.mean(r.dof_vel_rad_s[start:] ** 2)))
        ok = (
            detail["torso_bed_fraction"] >= c.contact_fraction_min
            and detail["joint_vel_rms_rad_s"] < c.jitter_rms_max_rad_s
        )
    else:
        wall = _elements_of_kind(r, "wall")
        bodies = LEAN_SUPPORT_BODY[task]
        touching = [any(b in bodies and e in wall for b, e in step) for step in r.contacts]
        first = next((i for i, t in enumerate(touching) if t), None)
        detail["first_contact_step"] = first
        detail["lean_hold_fraction"] = 0.0 if first is None else float(np.mean(touching[first:]))
        ok = first is not None and detail["lean_hold_fraction"] >= c.lean_hold_fraction_min
    ok = bool(ok and not detail["fell"])
    detail["success"] = ok
    return ok, detail
