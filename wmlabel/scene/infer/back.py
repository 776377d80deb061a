"""The back fitter: an inclined slab tangent to the back side of a resting, reclined trunk.

Frames: the robot's world frame (Z-up, metres).
"""

from __future__ import annotations

import math

import numpy as np

from wmlabel.scene.infer.candidate import Candidate, confidence_score, evidence
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics
from wmlabel.scene.infer.rect import Plane, box_from, fit_rect, unit
from wmlabel.scene.infer.support import support_need


def lower_tangent(
    xy: np.ndarray, r: np.ndarray, max_turn_deg: float = 45.0, step_deg: float = 0.25
) -> tuple[float, float]:
    """The 2-D supporting line under circles (centres ``xy`` (n, 2), radii ``r``) whose normal is
    nearest the +y axis among the lines that touch two circles (an edge of the circles' hull: a
    body lying on a plane rests on at least two points). Returns (turn angle rad of the normal from
    +y toward +x, offset along the normal); one touching circle only → angle 0."""
    ang = np.radians(np.arange(-max_turn_deg, max_turn_deg + step_deg / 2, step_deg))
    nrm = np.stack([np.sin(ang), np.cos(ang)], axis=1)  # (A, 2)
    support = xy @ nrm.T - r[:, None]  # (n, A)
    who = np.argmin(support, axis=0)
    switch = np.flatnonzero(who[1:] != who[:-1])
    if len(switch) == 0:
        i = int(np.argmin(np.abs(ang)))
    else:
        i = int(switch[np.argmin(np.abs(ang[switch]))])
    return float(ang[i]), float(support[who[i], i])


def fit_back(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """An inclined slab under the reclined trunk resting in frames [s, e).

    In the trunk's sagittal plane (spanned by the torso capsule's axis and the chest axis), the
    plane is the supporting line of the trunk geoms (capsule end spheres, head) from the back side
    that rests on two of them, nearest the chest direction: a torso lying flat gives the capsule's
    tangent plane; a head that sticks out backwards tilts it. The lateral axis is the trunk's.
    Incline = angle of the plane's normal from vertical (0° flat bed, 90° vertical back)."""
    anchor = cfg.back_bodies[0]
    b = kin.body_id(anchor)
    geoms = list(kin.geoms_of(cfg.back_bodies))
    caps = [g for g in geoms if kin.geom_is_capsule[g]]
    ev = evidence("back", kin, anchor, geoms, s, e)
    if not caps:
        return Candidate(
            "back", {**ev, "confidence": 0.0}, reason=f"body '{anchor}' has no capsule geom to fit a back to"
        )
    g0 = caps[0]
    n, a, lateral, smp, med, rad = _back_plane_axes(kin, s, e, geoms, g0, b)
    incline_deg = math.degrees(math.acos(float(np.clip(n[2], -1, 1))))
    recline_deg = 90.0 - incline_deg
    ev.update(incline_deg=round(incline_deg, 2), recline_deg=round(recline_deg, 2))
    depth = kin.sample_pos_m[s:e, smp] @ n - rad  # (F, n) back-side offset along n
    d_frames = depth.min(axis=1)
    d = float(np.median(d_frames))
    residual = float(np.sqrt(np.mean((d_frames - d) ** 2)))
    touching = np.median(depth, axis=0) <= d + cfg.contact_tolerance_m
    plane = Plane(origin=n * d, normal=n, a=a, b=lateral, thickness_m=cfg.back_thickness_m)
    contact = med[touching] - n[None] * rad[touching, None]
    ev.update(geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in smp[touching]}), residual_m=round(residual, 4))
    if recline_deg < cfg.min_back_tilt_deg:
        return Candidate(
            "back",
            {**ev, "confidence": 0.0},
            reason=f"trunk reclines {recline_deg:.1f}° < min_back_tilt_deg ({cfg.min_back_tilt_deg}°): it holds itself",
        )
    if contact[:, 2].min() < cfg.min_height_above_ground_m:
        return Candidate("back", {**ev, "confidence": 0.0}, reason="the back rests on the ground")
    core_ab = plane.local(contact)[:, :2]
    # the slab must be wide enough for the shoulders: widen the core laterally by the trunk's radius
    r0 = float(kin.geom_radius_m[g0])
    core_ab = np.concatenate([core_ab, core_ab + [0.0, r0], core_ab - [0.0, r0]])
    on_plane = np.concatenate([np.median(depth[:, touching], axis=0) <= d + 0.005] * 3)
    # a back surface pushes along n: it holds a body whose CoM falls out of the support (feet plus
    # seats already found) backwards, against n's horizontal part
    nh = np.array([n[0], n[1], 0.0])
    toward = -nh / np.linalg.norm(nh) if np.linalg.norm(nh) > 0.3 else None
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg, toward=toward)
    if need < cfg.confidence_threshold:
        return Candidate(
            "back",
            {**ev, "need": round(need, 4), "confidence": round(need, 4)},
            reason=f"no support needed: the feet and seats hold the CoM in {100 * (1 - need):.0f}% of the rest",
        )
    protect = np.flatnonzero(on_plane)
    rect, conflicts, why, kept = fit_rect(
        plane, core_ab, kin, smp[touching], cfg.back_margin_m, cfg.max_back_size_m, cfg, protect=protect
    )
    contact = contact[kept[: len(contact)]]
    score = confidence_score(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(conflict_frames=conflicts, **score)
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("back", ev, reason=why)
    box = box_from(plane, rect, "back", ev)
    return Candidate("back", ev, box=box, contact_xy=contact[:, :2])


def _back_plane_axes(kin: Kinematics, s: int, e: int, geoms: list[int], g0: int, b: int):
    """The back plane's normal ``n`` (out of the support, into the trunk), its up-slope axis ``a`` and lateral axis
    from the trunk geoms ``geoms`` resting in [s, e) (``g0`` the torso capsule, ``b`` the trunk body); also the
    trunk's sample indices, their median centres (n, 3) and radii."""
    ends = kin.capsule_ends_m[s:e, g0]  # (F, 2, 3)
    u = unit(np.median(ends[:, 1] - ends[:, 0], axis=0))
    if u[2] < 0:
        u = -u
    R = np.median(kin.body_rot[s:e, b], axis=0)
    chest = R[:, 0]
    n0 = unit(chest - (chest @ u) * u)
    lateral = unit(np.cross(n0, u))
    # circles of the trunk geoms in the sagittal plane, in (along u, along n0) coordinates
    smp = np.flatnonzero(np.isin(kin.sample_geom, geoms))
    med = np.median(kin.sample_pos_m[s:e, smp], axis=0)  # (n, 3)
    rad = kin.sample_radius_m[smp]
    xy = np.stack([med @ u, med @ n0], axis=1)
    phi, _ = lower_tangent(xy, rad)
    n = unit(math.cos(phi) * n0 + math.sin(phi) * u)
    a = unit(np.cross(lateral, n))  # in-plane, up the slope (≈ u)
    if a @ u < 0:
        a = -a
    lateral = np.cross(n, a)
    return n, a, lateral, smp, med, rad
