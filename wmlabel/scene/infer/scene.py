"""The inference itself: rests → candidates (seats, then backs, then walls) → the accepted boxes as a scene.

Frames: the robot's world frame (Z-up, metres, ground z = 0); the scene returned has ``frame = "robot"``.
"""

from __future__ import annotations

import math

import numpy as np

from wmlabel.errors import InputError
from wmlabel.motion import RobotMotion
from wmlabel.scene.infer.back import fit_back
from wmlabel.scene.infer.candidate import Candidate
from wmlabel.scene.infer.config import INFER_SPEC, InferConfig
from wmlabel.scene.infer.kinematics import forward_kinematics
from wmlabel.scene.infer.rest import body_rest_intervals
from wmlabel.scene.infer.seat import fit_seat
from wmlabel.scene.infer.wall import fit_wall
from wmlabel.scene.model import Box, Scene


def overlap(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Overlap of two frame intervals, as a fraction of the shorter one."""
    inter = min(a[1], b[1]) - max(a[0], b[0])
    return max(inter, 0) / max(min(a[1] - a[0], b[1] - b[0]), 1)


def same_box(x: Box, y: Box, tol_m: float) -> bool:
    """Two inferred boxes describe the same support: same orientation (within ~8°) and top planes
    within ``tol_m`` where they overlap."""
    Rx, Ry = x.rotation_matrix(), y.rotation_matrix()
    if Rx[:, 2] @ Ry[:, 2] < math.cos(math.radians(8.0)):
        return False
    top_x = np.asarray(x.center_m) + Rx[:, 2] * x.half_size_m[2]
    top_y = np.asarray(y.center_m) + Ry[:, 2] * y.half_size_m[2]
    if abs((top_y - top_x) @ Rx[:, 2]) > tol_m:
        return False
    return float(np.linalg.norm((top_y - top_x) - ((top_y - top_x) @ Rx[:, 2]) * Rx[:, 2])) < max(
        x.half_size_m[:2]
    ) + max(y.half_size_m[:2])


def infer_scene(motion: RobotMotion, profile, config: InferConfig | None = None) -> tuple[Scene, list[dict]]:
    """Infer the supports of ``motion`` (a clip of ``profile``): the scene (ground plus the accepted
    boxes, robot frame) and a report, one dict per candidate (accepted or not) with its evidence.

    Order matters: seats are fitted first (support need judged against the feet alone), then backs,
    then walls (need judged against feet plus the accepted seats' and backs' contact points), so a
    sitting robot's resting hand does not make a wall."""
    cfg = config or InferConfig()
    motion.check_for(profile, min_frames=2)
    missing = [
        b for b in (cfg.seat_bodies[:1] + cfg.back_bodies[:1] + (cfg.centre_body,)) if b not in profile.body_names
    ]
    if missing:
        raise InputError(
            f"scene inference: robot '{profile.name}' has no bodies {missing} (set seat_bodies / back_bodies / "
            f"centre_body)"
        )
    kin = forward_kinematics(motion, profile)
    accepted: list[Candidate] = []
    report: list[dict] = []

    def support_xy() -> np.ndarray:
        return np.concatenate([c.contact_xy for c in accepted]) if accepted else np.zeros((0, 2))

    def consider(cand: Candidate) -> None:
        ok = cand.box is not None and cand.confidence >= cfg.confidence_threshold
        if ok:
            for prev in accepted:
                if prev.role == cand.role and same_box(prev.box, cand.box, cfg.contact_tolerance_m):
                    ok = False
                    cand.reason = f"same support as '{prev.box.name}'"
                    break
        if ok:
            base = cand.role if cand.role != "wall" else f"wall_{cand.evidence['body'].split('_')[0]}"
            names = {c.box.name for c in accepted}
            name, k = base, 2
            while name in names:
                name, k = f"{base}_{k}", k + 1
            cand.box.name = name
            cand.evidence["name"] = name
            accepted.append(cand)
        elif not cand.reason:
            cand.reason = f"confidence {cand.confidence:.2f} < confidence_threshold {cfg.confidence_threshold}"
        report.append(cand.report(ok))

    for s, e in body_rest_intervals(kin, cfg.seat_bodies[0], cfg):
        consider(fit_seat(kin, s, e, np.zeros((0, 2)), cfg))
    for s, e in body_rest_intervals(kin, cfg.back_bodies[0], cfg):
        consider(fit_back(kin, s, e, support_xy(), cfg))
    wall_intervals: list[tuple[str, tuple[int, int]]] = []
    for body in cfg.wall_bodies:
        if body not in kin.body_names:
            continue
        side = body.split("_")[0]
        for iv in body_rest_intervals(kin, body, cfg):
            # an arm resting as one piece gives one wall, found from its first (most proximal) body
            if any(sd == side and overlap(iv, other) > 0.5 for sd, other in wall_intervals):
                continue
            wall_intervals.append((side, iv))
            consider(fit_wall(kin, body, iv[0], iv[1], support_xy(), cfg))

    boxes = [c.box for c in accepted]
    rejected = [r for r in report if not r["accepted"]]
    scene = Scene(
        name=f"inferred:{motion.clip_id}",
        boxes=boxes,
        frame="robot",
        source={
            "method": INFER_SPEC,
            "clip_id": motion.clip_id,
            "params": cfg.to_dict(),
            "rejected": [brief(r) for r in rejected],
        },
    )
    return scene, report


def brief(r: dict) -> dict:
    """A rejected candidate as kept in ``Scene.source`` (and thus in labels metadata)."""
    keep = ("role", "body", "start_s", "duration_s", "residual_m", "confidence", "reason")
    return {k: r[k] for k in keep if k in r}
