"""Support need: whether the body could stand unaided, i.e. its CoM's ground projection lies over its support.

Frames: the robot's world frame (Z-up, metres); polygons are ccw (x, y) arrays (:mod:`wmlabel.geometry`).
"""

from __future__ import annotations

import numpy as np

from wmlabel.geometry import convex_hull_xy, outside_offset
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics


def feet_hull(kin: Kinematics, t: int, tol_m: float) -> np.ndarray:
    """Convex hull (ccw) of the sole points on the ground in frame ``t`` (cached per frame)."""
    cache = kin.__dict__.setdefault("feet_hull", {})
    key = (t, tol_m)
    if key not in cache:
        sole = np.isin(kin.sample_geom, kin.sole_geoms)
        p = kin.sample_pos_m[t, sole]
        low = p[:, 2] - kin.sample_radius_m[sole] < tol_m
        cache[key] = convex_hull_xy(p[low, :2])
    return cache[key]


def support_need(
    kin: Kinematics,
    frames: np.ndarray,
    extra_support_xy: np.ndarray,
    cfg: InferConfig,
    toward: np.ndarray | None = None,
) -> float:
    """Fraction of ``frames`` in which the CoM's ground projection is more than ``support_margin_m``
    outside the convex hull of the soles on the ground plus ``extra_support_xy`` (contact points of
    supports already accepted): the body could not stand there unaided.

    ``toward`` (a horizontal unit vector): count only frames in which the CoM falls out of the
    polygon on that side (a wall pushes, it cannot pull: it can only hold a body falling toward it).
    With nothing on the ground at all, every frame needs support."""
    extra = np.asarray(extra_support_xy, dtype=np.float64).reshape(-1, 2)
    extra = convex_hull_xy(extra) if len(extra) > 2 else extra
    out = 0
    for t in frames:
        feet = feet_hull(kin, int(t), cfg.foot_ground_tolerance_m)
        off = outside_offset(kin.com_m[t, :2], convex_hull_xy(np.concatenate([feet, extra])) if len(extra) else feet)
        if off is None:
            out += 1
            continue
        dist = float(np.linalg.norm(off))
        if dist > cfg.support_margin_m and (toward is None or float(off @ toward[:2]) > 0.5 * dist):
            out += 1
    return out / max(len(frames), 1)
