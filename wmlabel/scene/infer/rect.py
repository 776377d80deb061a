"""Box fitting: a support plane, the rectangle of it under the contact points that no robot geom sinks into, the box.

Frames: the robot's world frame (Z-up, metres); plane-local coordinates are (along a, along b, height above).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmlabel.rotations import quat_canonical, quat_from_matrix
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics
from wmlabel.scene.model import Box


@dataclass
class Plane:
    """A support plane: ``origin`` on it, ``normal`` pointing out of the support into the body,
    in-plane axes ``a``, ``b`` with (a, b, normal) right-handed; the box lies below the plane."""

    origin: np.ndarray
    normal: np.ndarray
    a: np.ndarray
    b: np.ndarray
    thickness_m: float

    def local(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) world points → (..., 3) (along a, along b, height above the plane)."""
        q = p - self.origin
        return np.stack([q @ self.a, q @ self.b, q @ self.normal], axis=-1)


def plane_with_thickness(plane: Plane, thickness_m: float) -> Plane:
    """The same support plane with a box of ``thickness_m`` below it (a seat's top slab instead of a box down to
    the ground)."""
    return Plane(plane.origin, plane.normal, plane.a, plane.b, thickness_m=float(thickness_m))


def fit_rect(
    plane: Plane,
    core_ab: np.ndarray,
    kin: Kinematics,
    exclude_samples: np.ndarray,
    margin_m: float,
    max_size_m: float,
    cfg: InferConfig,
    reach_a0: float | None = None,
    protect: np.ndarray | None = None,
    own: tuple[np.ndarray, np.ndarray] | None = None,
    tolerated_frames: int | None = None,
) -> tuple[np.ndarray | None, int, str, np.ndarray]:
    """Footprint [a0, a1, b0, b1] of a box under ``plane``: the contact points ``core_ab`` plus
    ``margin_m``, trimmed so that no robot geom of any frame sinks more than the penetration
    tolerance into the box.

    A contact point over which some other geom passes through the box's volume (a thigh's end
    above the shin that hangs down in front of a seat) is dropped from the contact points, except
    the ``protect``-ed ones (the points that define the plane). Returns (rect or None, frames with a
    conflict at a protected point, reason, mask of the kept contact points).

    ``own`` = (samples, (T,) frame mask): the body's own contact with the support in those frames (hips and
    thighs sliding over a seat's edge while getting on, a hand gripping it) is no conflict. A contact point is
    dropped when a geom passes over it in more than ``tolerated_frames`` frames (default 2 % of the clip's)."""
    loc = plane.local(kin.sample_pos_m)  # (T, S, 3)
    r = kin.sample_radius_m[None, :] + np.zeros(loc.shape[:2])
    sinks = (loc[..., 2] - r < -cfg.penetration_tolerance_m) & (loc[..., 2] + r > -plane.thickness_m)
    sinks[:, exclude_samples] = False
    if own is not None:
        sinks[np.ix_(np.asarray(own[1], dtype=bool), np.asarray(own[0], dtype=np.int64))] = False
    t_idx, s_idx = np.nonzero(sinks)
    pa, pb, pr = loc[t_idx, s_idx, 0], loc[t_idx, s_idx, 1], r[t_idx, s_idx] + cfg.clearance_m
    # which contact points does a sinking geom pass over (frame count per point)?
    cover = (np.abs(pa[None] - core_ab[:, :1]) < pr[None]) & (np.abs(pb[None] - core_ab[:, 1:2]) < pr[None])  # (M, N)
    frames_over = np.array([len(np.unique(t_idx[c])) for c in cover]) if len(pa) else np.zeros(len(core_ab), dtype=int)
    tolerated = max(1, int(0.02 * kin.sample_pos_m.shape[0])) if tolerated_frames is None else tolerated_frames
    protected = np.zeros(len(core_ab), dtype=bool)
    if protect is not None:
        protected[protect] = True
    keep = protected | (frames_over <= tolerated)
    if not keep.any():
        keep[int(np.argmin(frames_over))] = True
    core_conflict_frames = int(len(np.unique(t_idx[np.any(cover[keep], axis=0)]))) if len(pa) else 0
    core = core_ab[keep]
    lo = core.min(axis=0)
    hi = core.max(axis=0)
    centre = 0.5 * (lo + hi)
    half_cap = 0.5 * max_size_m
    rect = np.array(
        [
            max(lo[0] - margin_m, centre[0] - half_cap),
            min(hi[0] + margin_m, centre[0] + half_cap),
            max(lo[1] - margin_m, centre[1] - half_cap),
            min(hi[1] + margin_m, centre[1] + half_cap),
        ]
    )
    if reach_a0 is not None:
        rect[0] = min(rect[0], reach_a0)
    rect = _trim(rect, lo, hi, pa, pb, pr)
    if min(rect[1] - rect[0], rect[3] - rect[2]) < cfg.min_box_size_m:
        return (
            None,
            core_conflict_frames,
            f"footprint narrower than min_box_size_m ({cfg.min_box_size_m} m) after clearing the body",
            keep,
        )
    return rect, core_conflict_frames, "", keep


def _trim(
    rect: np.ndarray, lo: np.ndarray, hi: np.ndarray, pa: np.ndarray, pb: np.ndarray, pr: np.ndarray
) -> np.ndarray:
    """Shrink ``rect`` [a0, a1, b0, b1] until no sinking sample (centre ``pa``, ``pb``, reach ``pr``) overlaps it,
    one edge per offender, the edge that clears it at the least loss of area. Offenders over the contact points'
    bounding box [``lo``, ``hi``] cannot be trimmed away and are left alone."""
    rect = rect.copy()
    in_core = (pa + pr > lo[0]) & (pa - pr < hi[0]) & (pb + pr > lo[1]) & (pb - pr < hi[1])
    pa, pb, pr = pa[~in_core], pb[~in_core], pr[~in_core]
    for _ in range(64):
        hit = (pa + pr > rect[0]) & (pa - pr < rect[1]) & (pb + pr > rect[2]) & (pb - pr < rect[3])
        if not hit.any():
            break
        # trim the edge that clears this offender at the least loss of area
        i = int(np.flatnonzero(hit)[0])
        options = []
        w, h = rect[1] - rect[0], rect[3] - rect[2]
        if pa[i] - pr[i] >= hi[0]:
            options.append(((rect[1] - (pa[i] - pr[i])) * h, 1, pa[i] - pr[i]))
        if pa[i] + pr[i] <= lo[0]:
            options.append((((pa[i] + pr[i]) - rect[0]) * h, 0, pa[i] + pr[i]))
        if pb[i] - pr[i] >= hi[1]:
            options.append(((rect[3] - (pb[i] - pr[i])) * w, 3, pb[i] - pr[i]))
        if pb[i] + pr[i] <= lo[1]:
            options.append((((pb[i] + pr[i]) - rect[2]) * w, 2, pb[i] + pr[i]))
        if not options:  # overlaps the core's bounding box only diagonally: drop it
            pa, pb, pr = np.delete(pa, i), np.delete(pb, i), np.delete(pr, i)
            continue
        _, edge, value = min(options)
        rect[edge] = value
    return rect


def box_from(plane: Plane, rect: np.ndarray, name: str, evidence: dict) -> Box:
    a0, a1, b0, b1 = rect
    centre = plane.origin + plane.a * (a0 + a1) / 2 + plane.b * (b0 + b1) / 2 - plane.normal * plane.thickness_m / 2
    R = np.stack([plane.a, plane.b, plane.normal], axis=1)
    q = quat_canonical(quat_from_matrix(R))
    half = [(a1 - a0) / 2, (b1 - b0) / 2, plane.thickness_m / 2]
    return Box(
        name=name, center_m=centre.tolist(), half_size_m=half, quat_wxyz=q.tolist(), kind="inferred", evidence=evidence
    )


def horizontal(v: np.ndarray) -> np.ndarray:
    h = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(h)
    return h / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)
