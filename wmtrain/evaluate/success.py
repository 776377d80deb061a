"""Success criteria of the paper's Table II, written down exactly (see docs/evaluation.md).

The paper states them in words ("Metrics"); these are the readings we implement:

- **no fall** (every task): the environment did not terminate for falling, and no body other than the feet
  touches the ground during the trial.
- **sit** — "achieves the sitting posture and contact with chairs without falling": over the final
  ``final_window_s``, the pelvis touches a chair box in at least ``contact_fraction_min`` of the steps (contact,
  what separates a sit from a "fake-sit"), the pelvis height is within ``posture_height_tol_m`` of the
  reference's and the torso (``torso_link``'s z axis, not the pelvis's) is within ``upright_tol_rad`` of world up
  (the sitting posture: a robot slumped forward or backward on the seat has not sat); and no fall.
- **lie** — "completes the lying-down motion as intended, maintaining stability without any abnormal oscillations
  or jittering": over the final ``final_window_s``, the torso touches a bed box in at least
  ``contact_fraction_min`` of the steps (completed), the joint-velocity RMS is below ``jitter_rms_max_rad_s`` (no
  jitter) and the root's linear-speed RMS is below ``rest_root_speed_max_m_s`` (no rocking of the whole body on
  the bed: oscillation); and no fall.
- **lean** (shoulder or elbow) — "free swing and disturbance resistance of the non-weight-bearing leg, tested at
  raised heights of 0.1 / 0.2 / 0.3 m", with "one side of the body bearing weight against a support": the side is
  the clip's own (the free leg is the one whose ankle rises highest in the reference; the support is the other
  side's elbow, or its shoulder or the torso). From the supporting body's first contact with a wall box to the
  end, that contact is held in at least ``lean_hold_fraction_min`` of the steps (the support holds under the
  pushes); while the reference holds the free foot raised, the robot's free foot touches nothing in at least
  ``free_leg_clear_fraction_min`` of the steps (it swings free, not dragged along the floor) and its rise above
  its starting height is within ``raise_tol_m`` of the condition's raise (``Rollout.info["raise_m"]``; the
  reference's own raise when absent); and no fall (the disturbance is resisted).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmlabel.rotations import quat_rotate
from wmtrain.evaluate.rollout import Rollout

TASKS = ("sit", "lie", "lean-shoulder", "lean-elbow")
FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
TORSO_BODY = "torso_link"
SIDES = ("left", "right")
# supporting bodies of a lean, {side} = the supporting (wall) side
LEAN_SUPPORT_BODIES = {
    "lean-shoulder": ("{side}_shoulder_pitch_link", "{side}_shoulder_roll_link", "{side}_shoulder_yaw_link",
                      TORSO_BODY),
    "lean-elbow": ("{side}_elbow_link",),
}


@dataclass
class SuccessCriteria:
    final_window_s: float = 1.0
    contact_fraction_min: float = 0.8
    posture_height_tol_m: float = 0.10
    upright_tol_rad: float = 0.7854  # 45°, torso_link's z axis against world up
    jitter_rms_max_rad_s: float = 0.5
    rest_root_speed_max_m_s: float = 0.1
    lean_hold_fraction_min: float = 0.9
    # the reference holds the free foot raised where its ankle is above its start by this share of its peak rise
    raised_share: float = 0.8
    free_leg_clear_fraction_min: float = 0.9
    raise_tol_m: float = 0.05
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


def tilt_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle between a body's z axis (orientation ``quat_wxyz``, body → world) and world up."""
    z = quat_rotate(quat_wxyz, np.array([0.0, 0.0, 1.0]))
    return np.arccos(np.clip(z[..., 2], -1.0, 1.0))


torso_tilt_rad = tilt_rad  # the name the sit rule reads it by


def _torso_quat(r: Rollout) -> np.ndarray:
    if r.torso_quat_wxyz is None:
        raise ValueError(f"the sit rule reads the torso's orientation ({TORSO_BODY}); this rollout has none")
    return r.torso_quat_wxyz


def free_leg_side_of(body_names: list[str], body_pos_m: np.ndarray) -> str:
    """'left' or 'right': the leg whose ankle rises highest above its starting height in ``body_pos_m`` (T, B, 3)
    (the reference's: the free, non-weight-bearing leg of a lean)."""
    rise = {}
    for side in SIDES:
        name = f"{side}_ankle_roll_link"
        if name in body_names:
            z = body_pos_m[:, body_names.index(name), 2]
            rise[side] = float(z.max() - z[0])
        else:
            rise[side] = -np.inf
    return max(rise, key=rise.get)


def _lean(task: str, r: Rollout, c: SuccessCriteria, detail: dict) -> bool:
    free = r.info.get("free_leg_side") or free_leg_side_of(r.body_names, r.ref_body_pos_m)
    support = "left" if free == "right" else "right"
    detail["free_leg_side"] = free
    wall = _elements_of_kind(r, "wall")
    bodies = tuple(b.format(side=support) for b in LEAN_SUPPORT_BODIES[task])
    touching = [any(b in bodies and e in wall for b, e in step) for step in r.contacts]
    first = next((i for i, t in enumerate(touching) if t), None)
    detail["first_contact_step"] = first
    detail["lean_hold_fraction"] = 0.0 if first is None else float(np.mean(touching[first:]))
    hold = first is not None and detail["lean_hold_fraction"] >= c.lean_hold_fraction_min

    ankle = f"{free}_ankle_roll_link"
    if ankle not in r.body_names:
        raise ValueError(f"the lean rule reads the free foot ({ankle}); this rollout has no such body")
    b = r.body_names.index(ankle)
    ref_rise = r.ref_body_pos_m[:, b, 2] - r.ref_body_pos_m[0, b, 2]
    rise = r.body_pos_m[:, b, 2] - r.body_pos_m[0, b, 2]
    target = float(r.info.get("raise_m", ref_rise.max()))
    raised = np.nonzero(ref_rise >= c.raised_share * max(float(ref_rise.max()), 1e-6))[0]
    detail["raise_target_m"] = target
    detail["raised_steps"] = int(len(raised))
    if len(raised) == 0 or ref_rise.max() <= 0.0:
        detail.update(free_leg_clear_fraction=0.0, free_leg_rise_m=0.0)
        return False
    clear = [not any(bb == ankle for bb, _ in r.contacts[i]) for i in raised]
    detail["free_leg_clear_fraction"] = float(np.mean(clear))
    detail["free_leg_rise_m"] = float(np.median(rise[raised]))
    swing = (
        detail["free_leg_clear_fraction"] >= c.free_leg_clear_fraction_min
        and abs(detail["free_leg_rise_m"] - target) <= c.raise_tol_m
    )
    return bool(hold and swing)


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
        detail["torso_tilt_rad"] = float(np.mean(tilt_rad(_torso_quat(r)[start:])))
        ok = (
            detail["pelvis_chair_fraction"] >= c.contact_fraction_min
            and detail["pelvis_height_error_m"] <= c.posture_height_tol_m
            and detail["torso_tilt_rad"] <= c.upright_tol_rad
        )
    elif task == "lie":
        bed = _elements_of_kind(r, "bed")
        detail["torso_bed_fraction"] = _fraction_touching(r, (TORSO_BODY,), bed, start)
        detail["joint_vel_rms_rad_s"] = float(np.sqrt(np.mean(r.dof_vel_rad_s[start:] ** 2)))
        detail["root_speed_rms_m_s"] = float(np.sqrt(np.mean(np.sum(r.root_lin_vel_m_s[start:] ** 2, axis=-1))))
        ok = (
            detail["torso_bed_fraction"] >= c.contact_fraction_min
            and detail["joint_vel_rms_rad_s"] < c.jitter_rms_max_rad_s
            and detail["root_speed_rms_m_s"] < c.rest_root_speed_max_m_s
        )
    else:
        ok = _lean(task, r, c, detail)
    ok = bool(ok and not detail["fell"])
    detail["success"] = ok
    return ok, detail
