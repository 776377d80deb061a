"""The wall fitter: a vertical slab beside a resting shoulder / elbow / hand, away from the body centre.

Frames: the robot's world frame (Z-up, metres).
"""

from __future__ import annotations

import math

import numpy as np

from wmlabel.scene.infer.candidate import Candidate, confidence_score, evidence
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics
from wmlabel.scene.infer.rect import Plane, box_from, fit_rect, horizontal, unit
from wmlabel.scene.infer.rest import resting_geoms
from wmlabel.scene.infer.support import support_need


def fit_wall(kin: Kinematics, body: str, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A vertical slab beside ``body`` (an arm body) resting in frames [s, e).

    The wall's normal is horizontal, from the geom toward the body centre (``centre_body``),
    snapped to the trunk's forward/lateral axis within ``wall_snap_deg``; the plane is tangent to
    the geom's far side. Other resting arm geoms of the same side within ``contact_tolerance_m``
    of the plane touch it too."""
    side = body.split("_")[0] if body.split("_")[0] in ("left", "right") else ""
    same_side = [x for x in cfg.wall_bodies if not side or x.startswith(side + "_")]
    anchor_geoms = kin.geoms_of([body])
    ev = evidence("wall", kin, body, anchor_geoms, s, e)
    if not anchor_geoms:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason=f"body '{body}' has no collision geom")
    c = kin.body_id(cfg.centre_body)
    a_smp = np.flatnonzero(np.isin(kin.sample_geom, anchor_geoms))
    geom_c = np.median(kin.sample_pos_m[s:e, a_smp].mean(axis=1), axis=0)
    centre = np.median(kin.body_pos_m[s:e, c], axis=0)
    away = geom_c - centre
    away[2] = 0.0
    if np.linalg.norm(away) < 0.05:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason="geom is not beside the body centre")
    v = unit(away)  # into the wall
    Rc = np.median(kin.body_rot[s:e, c], axis=0)
    best = None
    for ax in (Rc[:, 0], Rc[:, 1]):
        h = horizontal(ax)
        for sgn in (1.0, -1.0):
            ang = math.degrees(math.acos(float(np.clip(v @ (sgn * h), -1, 1))))
            if ang <= cfg.wall_snap_deg and (best is None or ang < best[0]):
                best = (ang, sgn * h)
    if best is not None:
        v = best[1]
    resting = resting_geoms(kin, same_side, s, e, cfg)
    smp = np.flatnonzero(np.isin(kin.sample_geom, sorted(set(resting) | set(anchor_geoms))))
    reach = kin.sample_pos_m[s:e, smp] @ v + kin.sample_radius_m[smp]  # (F, n)
    # the outermost resting arm geom touches the wall (whichever body's rest found the candidate)
    d_frames = reach.max(axis=1)
    d = float(np.median(d_frames))
    residual = float(np.sqrt(np.mean((d_frames - d) ** 2)))
    touching = np.median(reach, axis=0) >= d - cfg.contact_tolerance_m
    outer = int(kin.sample_geom[smp[int(np.argmax(np.median(reach, axis=0)))]])
    ev["body"] = kin.body_names[int(kin.geom_body[outer])]
    n = -v
    z = np.array([0.0, 0.0, 1.0])
    plane = Plane(origin=v * d, normal=n, a=z, b=np.cross(n, z), thickness_m=cfg.wall_thickness_m)
    contact = (
        np.median(kin.sample_pos_m[s:e, smp[touching]], axis=0) + v[None] * kin.sample_radius_m[smp[touching], None]
    )
    height = float(contact[:, 2].min())
    ev.update(normal=[round(x, 4) for x in n.tolist()], distance_m=round(d, 4))
    if height < cfg.min_height_above_ground_m:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason="contact is at the ground")
    core_ab = plane.local(contact)[:, :2]
    # a wall stands on the ground (local a = height above it) unless the body is in the way
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg, toward=v)
    if need < cfg.confidence_threshold:
        return Candidate(
            "wall",
            {**ev, "need": round(need, 4), "confidence": round(need, 4)},
            reason=f"no support needed: the body does not fall toward this side in {100 * (1 - need):.0f}% of the rest",
        )
    on_plane = np.flatnonzero(np.median(reach[:, touching], axis=0) >= d - 0.005)
    rect, conflicts, why, kept = fit_rect(
        plane, core_ab, kin, smp[touching], cfg.wall_margin_m, cfg.max_wall_size_m, cfg, reach_a0=0.0, protect=on_plane
    )
    contact = contact[kept]
    score = confidence_score(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(
        geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in smp[touching]}),
        residual_m=round(residual, 4),
        conflict_frames=conflicts,
        **score,
    )
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("wall", ev, reason=why)
    box = box_from(plane, rect, "wall", ev)
    return Candidate("wall", ev, box=box, contact_xy=contact[:, :2])
