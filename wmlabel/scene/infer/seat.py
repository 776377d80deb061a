"""The seat fitter: a horizontal box top under a resting pelvis / hips (on the buttocks when the feet are off the
ground), standing on the ground or, when the legs pass under it, its top slab.

Frames: the robot's world frame (Z-up, metres, ground z = 0).
"""

from __future__ import annotations

import numpy as np

from wmlabel.scene.infer.candidate import Candidate, confidence_score, evidence
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics
from wmlabel.scene.infer.rect import Plane, box_from, fit_rect, horizontal, plane_with_thickness
from wmlabel.scene.infer.rest import resting_geoms
from wmlabel.scene.infer.support import feet_hull, support_need

#: how many times the lowest contact points may be dropped for the next lowest (a thigh sloping down from a high
#: stool rests on its buttocks: the samples along the thigh, 5 per capsule, are dropped one height at a time)
HEIGHT_TRIES = 8


def fit_seat(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A horizontal seat under the seat bodies resting in frames [s, e). A body that rests with its feet off the
    ground rests on something under its buttocks: the seat is then anchored there (:func:`fit_perch`). With a foot
    on the ground, or when the perch gives no usable seat, it is fitted on the seat bodies' lowest points
    (:func:`fit_seat_on_lowest`); of a failed perch and that, the more confident is returned."""
    perch = None
    if cfg.perch_reach_m > 0.0 and feet_off_ground(kin, np.arange(s, e), cfg) >= 0.5:
        perch = fit_perch(kin, s, e, extra_support_xy, cfg)
        if perch.box is not None and perch.confidence >= cfg.confidence_threshold:
            return perch
    cand = fit_seat_on_lowest(kin, s, e, extra_support_xy, cfg)
    if perch is not None and (perch.confidence > cand.confidence or cand.box is None and perch.box is not None):
        return perch
    return cand


def fit_seat_on_lowest(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A horizontal seat under the lowest points of the seat bodies resting in frames [s, e).

    Top height = the lowest surface point (median over the rest) of the resting seat geoms (sphere
    or capsule surface, not body origins); seat geoms and resting hands (``seat_contact_bodies``)
    within ``contact_tolerance_m`` above it are in contact and span the footprint; the box stands
    on the ground, oriented with the pelvis' heading. When the lowest points cannot carry a seat
    (another geom passes below them: a thigh's end over the shin hanging in front of the seat),
    they are dropped and the next lowest set the height (up to ``HEIGHT_TRIES`` times). When no box down to the
    ground fits under the contact points (the legs pass under the top: feet hanging under a high stool,
    on its rung, under a table), the seat is its top slab, ``seat_slab_thickness_m`` thick."""
    anchor = cfg.seat_bodies[0]
    geoms = resting_geoms(kin, cfg.seat_bodies, s, e, cfg)
    ev = evidence("seat", kin, anchor, geoms, s, e)
    if not geoms:
        return Candidate("seat", {**ev, "confidence": 0.0}, reason="no seat geoms rest")
    all_smp = np.flatnonzero(np.isin(kin.sample_geom, geoms))
    # (F, n) lowest point of each sample sphere
    all_low = kin.sample_pos_m[s:e, all_smp, 2] - kin.sample_radius_m[all_smp]
    usable = np.ones(len(all_smp), dtype=bool)
    hands = [g for g in resting_geoms(kin, cfg.seat_contact_bodies, s, e, cfg) if g not in geoms]
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg)
    if need < cfg.confidence_threshold:  # confidence <= need: no fit can pass (saves the fit's time)
        return Candidate(
            "seat",
            {**ev, "need": round(need, 4), "confidence": round(need, 4)},
            reason=f"no support needed: the CoM is over the feet in {100 * (1 - need):.0f}% of the rest",
        )
    heading = horizontal(np.median(kin.body_rot[s:e, kin.body_id(anchor)][:, :, 0], axis=0))
    tolerated = max(1, int(0.02 * (e - s)))
    best = None
    for _attempt in range(HEIGHT_TRIES):
        smp, low = all_smp[usable], all_low[:, usable]
        low_med = np.median(low, axis=0)
        h = float(low_med.min())
        if h < cfg.min_height_above_ground_m:
            return Candidate(
                "seat",
                {**ev, "height_m": round(h, 4), "confidence": 0.0},
                reason=f"rests on the ground (lowest point {h:.3f} m < min_height_above_ground_m)",
            )
        n_seat = len(smp)
        smp, low_med = _with_hands(kin, s, e, smp, low_med, hands, h, cfg)
        touching = low_med <= h + cfg.contact_tolerance_m
        is_seat_body = np.arange(len(smp)) < n_seat
        up = np.array([0.0, 0.0, 1.0])
        plane = Plane(origin=h * up, normal=up, a=heading, b=np.cross(up, heading), thickness_m=h)
        t_smp = smp[touching]
        core = np.median(kin.sample_pos_m[s:e, t_smp], axis=0)
        # the points that set the height
        lowest = np.flatnonzero((low_med[touching] <= h + 0.005) & is_seat_body[touching])
        # residual: how far the per-frame support height strays from the fitted (fixed) top
        residual = float(np.sqrt(np.mean((low.min(axis=1) - h) ** 2)))
        fitted, support = _fit_top(kin, (h, plane, t_smp, core, residual), lowest, tolerated, cfg)
        if best is None or fitted[5] is not None or best[0][5] is None:
            best = (fitted, support)
        if fitted[5] is not None and fitted[6] <= tolerated:
            break
        drop = np.isin(all_smp, t_smp[lowest])
        if drop.all() or not (usable & ~drop).any():
            break
        usable &= ~drop
    return _candidate(kin, ev, best, need, s, e, cfg)


def _candidate(kin: Kinematics, ev: dict, fitted: tuple, need: float, s: int, e: int, cfg: InferConfig) -> Candidate:
    """The seat candidate of a fitted top ``fitted`` = ((*top, rect, conflicts, reason, kept), support) from
    :func:`_fit_top`: evidence, confidence, box."""
    (h, plane, t_smp, core, residual, rect, conflicts, why, kept), ev["support"] = fitted
    score = confidence_score(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(
        geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in t_smp[kept]}),
        height_m=round(h, 4),
        residual_m=round(residual, 4),
        conflict_frames=conflicts,
        **score,
    )
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("seat", ev, reason=why)
    box = box_from(plane, rect, "seat", ev)
    return Candidate("seat", ev, box=box, contact_xy=core[kept, :2])


def fit_perch(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A seat under a body perched in frames [s, e) with its feet off the ground (a high stool): it rests on
    something under its buttocks, so the top is at the anchor's (pelvis geom's) lowest point, median over the
    rest. Seat and contact samples (``seat_bodies``, ``seat_contact_bodies``) whose median lowest point lies
    within [-``penetration_tolerance_m``, +``contact_tolerance_m``] of it touch it and span the footprint. While
    the anchor is within ``perch_reach_m`` of where it rests, next to the rest (:func:`near_rest_frames`: getting
    on, perching, getting off), those bodies' own geoms in the seat (hips and thighs sliding back over its edge,
    thighs sloping over its front, a hand gripping it) are their contact with it, not a body passing through it;
    any other geom, and these ones farther away, trims it. A box down to the ground, else its top slab."""
    anchor = cfg.seat_bodies[0]
    ev = evidence("seat", kin, anchor, kin.geoms_of([anchor]), s, e)
    ev["anchor"] = "buttocks"
    anc = np.flatnonzero(np.isin(kin.sample_geom, kin.geoms_of([anchor])))
    own = np.flatnonzero(np.isin(kin.sample_geom, kin.geoms_of(cfg.seat_bodies + cfg.seat_contact_bodies)))
    if len(anc) == 0:
        return Candidate("seat", {**ev, "confidence": 0.0}, reason=f"anchor '{anchor}' has no collision geom")
    anc_low = (kin.sample_pos_m[s:e, anc, 2] - kin.sample_radius_m[anc]).min(axis=1)  # (F,) per frame
    h = float(np.median(anc_low))
    if h < cfg.min_height_above_ground_m:
        return Candidate("seat", {**ev, "height_m": round(h, 4), "confidence": 0.0}, reason="rests on the ground")
    own_low = np.median(kin.sample_pos_m[s:e, own, 2] - kin.sample_radius_m[own], axis=0)
    is_anc = np.isin(own, anc)
    anc_min = float(own_low[is_anc].min())  # the anchor sample that sets the height (≈ h)
    touching = (own_low >= h - cfg.penetration_tolerance_m) & (own_low <= h + cfg.contact_tolerance_m)
    touching |= is_anc & (own_low <= anc_min + 0.005)
    t_smp = own[touching]
    lowest = np.flatnonzero(is_anc[touching] & (own_low[touching] <= anc_min + 0.005))
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg)
    heading = horizontal(np.median(kin.body_rot[s:e, kin.body_id(anchor)][:, :, 0], axis=0))
    up = np.array([0.0, 0.0, 1.0])
    plane = Plane(origin=h * up, normal=up, a=heading, b=np.cross(up, heading), thickness_m=h)
    core = np.median(kin.sample_pos_m[s:e, t_smp], axis=0)
    residual = float(np.sqrt(np.mean((anc_low - h) ** 2)))
    frames = near_rest_frames(kin, anchor, s, e, cfg.perch_reach_m)
    tolerated = max(1, int(0.02 * (e - s)))
    fitted = _fit_top(kin, (h, plane, t_smp, core, residual), lowest, tolerated, cfg, own=(own, frames))
    return _candidate(kin, ev, fitted, need, s, e, cfg)


def near_rest_frames(kin: Kinematics, body: str, s: int, e: int, reach_m: float) -> np.ndarray:
    """(T,) mask of the frames around the rest [s, e) of ``body``, the rest included, in which its origin stays
    within ``reach_m`` horizontally of its median rest position (one run: the body getting there and leaving)."""
    xy = kin.body_pos_m[:, kin.body_id(body), :2]
    near = np.linalg.norm(xy - np.median(xy[s:e], axis=0), axis=1) <= reach_m
    near[s:e] = True
    out = np.zeros(len(near), dtype=bool)
    a, b = s, e
    while a > 0 and near[a - 1]:
        a -= 1
    while b < len(near) and near[b]:
        b += 1
    out[a:b] = True
    return out


def feet_off_ground(kin: Kinematics, frames: np.ndarray, cfg: InferConfig) -> float:
    """Fraction of ``frames`` in which no sole is on the ground (within ``foot_ground_tolerance_m``)."""
    return float(np.mean([len(feet_hull(kin, int(t), cfg.foot_ground_tolerance_m)) == 0 for t in frames]))


def _fit_top(kin: Kinematics, top: tuple, lowest: np.ndarray, tolerated: int, cfg: InferConfig, own=None) -> tuple:
    """The seat box under ``top`` = (height, plane, contact samples, their median positions, residual): down to the
    ground, or, when that cannot be placed (no footprint, or more than ``tolerated`` conflict frames), the top slab
    of ``seat_slab_thickness_m`` when it does better; ``own`` as in :func:`fit_rect`. Returns
    ((*top, rect, conflicts, reason, kept), support)."""
    h, plane, t_smp, core, residual = top
    fitted = (*top, *_footprint(kin, plane, core, t_smp, lowest, cfg, own))
    if (fitted[5] is None or fitted[6] > tolerated) and 0.0 < cfg.seat_slab_thickness_m < h:
        slab = plane_with_thickness(plane, cfg.seat_slab_thickness_m)
        on_slab = (h, slab, t_smp, core, residual, *_footprint(kin, slab, core, t_smp, lowest, cfg, own))
        if on_slab[5] is not None and (fitted[5] is None or on_slab[6] <= fitted[6]):
            return on_slab, "slab"
    return fitted, "ground"


def _footprint(kin: Kinematics, plane: Plane, core: np.ndarray, t_smp: np.ndarray, lowest: np.ndarray, cfg, own=None):
    """:func:`fit_rect` of a seat top ``plane`` over its contact samples ``t_smp`` (median positions ``core``), the
    ``lowest`` ones (that set the height) protected: (rect or None, conflict frames, reason, kept points). With the
    body's ``own`` contact tolerated (a perch), a contact point that any other geom passes over is dropped."""
    return fit_rect(
        plane,
        plane.local(core)[:, :2],
        kin,
        t_smp,
        cfg.seat_margin_m,
        cfg.max_seat_size_m,
        cfg,
        protect=lowest,
        own=own,
        tolerated_frames=None if own is None else 0,
    )


def _with_hands(
    kin: Kinematics, s: int, e: int, smp: np.ndarray, low_med: np.ndarray, hands: list[int], h: float, cfg: InferConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Hands resting beside the hips at seat height ``h`` touch the seat too: the seat samples ``smp`` and their
    median lowest points ``low_med`` with those of the hand samples at that height appended."""
    if not hands:
        return smp, low_med
    xs = np.flatnonzero(np.isin(kin.sample_geom, hands))
    xl = np.median(kin.sample_pos_m[s:e, xs, 2] - kin.sample_radius_m[xs], axis=0)
    near = (xl >= h - cfg.penetration_tolerance_m) & (xl <= h + cfg.contact_tolerance_m)
    return np.concatenate([smp, xs[near]]), np.concatenate([low_med, xl[near]])
