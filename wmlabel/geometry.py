"""Plain geometry shared by every stage: runs of True in a frame mask, contact states with hysteresis and a minimum
duration, planar convex hulls, point–polygon offsets.

Conventions:

- **Frame intervals are half-open** ``[start, stop)``: frames ``start .. stop - 1`` are in the run, ``stop - start``
  is its length, and ``mask[start:stop]`` selects it. Every interval this module returns follows that convention.
- Polygons are (n, 2) arrays of ground-plane points (world x, y in metres) in counter-clockwise order; a 1- or
  2-point "polygon" is a point or a segment, a (0, 2) array an empty one.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

#: points are rounded to this many decimals (1 µm) before a hull is taken, so that exact duplicates and
#: collinear points from a kinematic replay are recognised as such
HULL_DECIMALS = 6


def runs_of_true(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ``[start, stop)`` frame intervals of each run of True in a 1-D mask, in order."""
    x = np.concatenate([[0], np.asarray(mask, dtype=bool).astype(np.int8).reshape(-1), [0]])
    d = np.diff(x)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def hysteresis(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Contact state along axis 0 (frames) of a (T,) or (T, B) pair of masks: it switches on in a frame where ``on``
    holds and stays on until a frame where ``off`` holds; it starts off. ``on`` and ``off`` must exclude each other
    (two thresholds, e.g. "closer than 2 cm" and "farther than 4 cm"), so that the state is the last of the two
    events seen, carried forward: vectorised over frames and columns."""
    on = np.asarray(on, dtype=bool)
    off = np.asarray(off, dtype=bool)
    if on.shape != off.shape:
        raise ValueError(f"hysteresis: on {on.shape} and off {off.shape} differ")
    if len(on) == 0:
        return on.copy()
    frames = np.arange(len(on)).reshape((-1,) + (1,) * (on.ndim - 1))
    last = np.maximum.accumulate(np.where(on | off, frames, -1), axis=0)
    state = np.take_along_axis(on, np.maximum(last, 0), axis=0)
    return state & (last >= 0)


def min_duration(state: np.ndarray, n: int) -> np.ndarray:
    """A (T,) or (T, B) state mask with, per column, the off-runs shorter than ``n`` frames between two on-runs
    filled, then the on-runs shorter than ``n`` frames dropped: every state lasts at least ``n`` frames, apart from
    runs cut by the clip's ends (judged by their visible length; a gap at an end is never filled)."""
    out = np.array(state, dtype=bool)
    if n <= 1 or out.size == 0:
        return out
    cols = out.reshape(len(out), -1)
    for b in np.flatnonzero(cols.any(axis=0)):
        col = cols[:, b]
        for a, e in runs_of_true(~col):
            if a > 0 and e < len(col) and e - a < n:
                col[a:e] = True
        for a, e in runs_of_true(col):
            if e - a < n:
                col[a:e] = False
    return out


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (m, 2) of (n, 2) points, by ``scipy.spatial.ConvexHull`` (Qhull).

    Points are rounded to 1 µm (:data:`HULL_DECIMALS`); duplicate and collinear points are dropped. The hull starts
    at its lowest-leftmost vertex (smallest x, then smallest y), so equal point sets give equal arrays. One or two
    distinct points give themselves (a point or a segment, sorted), all-collinear points the segment between their
    two extremes, no points an empty (0, 2) array."""
    pts = np.unique(np.round(np.asarray(points, dtype=np.float64).reshape(-1, 2), HULL_DECIMALS), axis=0)
    if len(pts) <= 2:
        return pts.astype(np.float64)
    try:
        verts = ConvexHull(pts).vertices  # counter-clockwise for 2-D input
    except QhullError:  # all points on one line: the hull is the segment between the extremes
        return pts[[0, -1]]
    hull = pts[verts]
    first = int(np.lexsort((hull[:, 1], hull[:, 0]))[0])
    return np.roll(hull, -first, axis=0)


def outside_offset(point_xy: np.ndarray, polygon: np.ndarray) -> np.ndarray | None:
    """Vector (2,) from the nearest point of a ccw convex ``polygon`` to ``point_xy``: zero inside, None for an
    empty polygon. A 1- or 2-point polygon is a point or a segment (it has no inside)."""
    p = np.asarray(point_xy, dtype=np.float64)
    n = len(polygon)
    if n == 0:
        return None
    if n == 1:
        return p - polygon[0]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    if n >= 3:
        e = b - a
        w = p - a
        if np.all(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] >= 0):
            return np.zeros(2)
    else:
        a, b = polygon[:1], polygon[1:]
    e = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-18), 0, 1)
    near = a + t[:, None] * e
    k = int(np.argmin(np.linalg.norm(p - near, axis=1)))
    return p - near[k]


def distance_outside(point_xy, polygon: np.ndarray) -> float:
    """How far ``point_xy`` lies outside a ccw convex ``polygon`` (m): 0 inside, inf for an empty polygon."""
    off = outside_offset(np.asarray(point_xy, dtype=np.float64)[:2], polygon)
    return float("inf") if off is None else float(np.hypot(off[0], off[1]))


# ----------------------------------------------------------------------------- batched, over frames


def hulls_by_frame(points_xy: np.ndarray, frame: np.ndarray, num_frames: int) -> list[np.ndarray]:
    """The ccw convex hull of each frame's points (``frame`` sorted), for all frames at once.

    Gift wrapping (Jarvis march) run side by side over frames on padded (F, k) arrays: from the
    lowest-leftmost point, the next vertex is the point with the smallest counter-clockwise turn
    from the previous edge (the farthest among exact ties, so collinear points are skipped). Cost
    O(k · h) per frame with h hull vertices, a few µs for the G1's ~28 sole points. Points are
    rounded to 1 µm like :func:`convex_hull_xy`, whose result it reproduces."""
    out: list[np.ndarray] = [np.zeros((0, 2))] * num_frames
    if len(points_xy) == 0:
        return out
    pts = np.round(np.asarray(points_xy, dtype=np.float64), HULL_DECIMALS)
    frame = np.asarray(frame, dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    counts = np.diff(np.r_[starts, len(pts)])
    frames_present = frame[starts]
    F, k = len(starts), int(counts.max())
    local = np.arange(k)[None, :]
    valid = local < counts[:, None]
    Pp = pts[np.where(valid, starts[:, None] + local, starts[:, None])]  # (F, k, 2)
    # a frame whose points equal the previous frame's (a planted foot replayed kinematically)
    # reuses its hull: wrap only the frames that changed
    same = np.zeros(F, dtype=bool)
    if F > 1:
        same[1:] = (
            (counts[1:] == counts[:-1])
            & np.all(Pp[1:] == Pp[:-1], axis=(1, 2))
            & (frames_present[1:] == frames_present[:-1] + 1)
        )
    new = np.flatnonzero(~same)
    src = np.maximum.accumulate(np.where(same, 0, np.arange(F)))  # frame whose hull each frame reuses
    hn = _jarvis(Pp[new], valid[new], counts[new])
    pos_in_new = np.searchsorted(new, src)
    for g in range(F):
        out[int(frames_present[g])] = hn[pos_in_new[g]]
    return out


def _jarvis(Pp: np.ndarray, valid: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    """Gift wrapping over padded (F, k, 2) point sets; see :func:`hulls_by_frame`."""
    F, k = Pp.shape[0], Pp.shape[1]
    X, Y = Pp[..., 0], Pp[..., 1]
    rows = np.arange(F)
    minx = np.where(valid, X, np.inf).min(axis=1)
    start = np.argmin(np.where(valid & (X == minx[:, None]), Y, np.inf), axis=1)
    verts = np.full((F, k + 1), -1, dtype=np.int64)
    verts[:, 0] = start
    nverts = np.ones(F, dtype=np.int64)
    cur = start.copy()
    dx, dy = np.zeros(F), -np.ones(F)  # previous edge direction: straight down
    live = np.ones(F, dtype=bool)
    two_pi = 2.0 * np.pi
    for _ in range(k):
        if not live.any():
            break
        cx, cy = X[rows, cur], Y[rows, cur]
        vx, vy = X - cx[:, None], Y - cy[:, None]
        d2 = vx * vx + vy * vy
        ok = valid & (d2 > 0.0)
        ang = np.arctan2(dx[:, None] * vy - dy[:, None] * vx, dx[:, None] * vx + dy[:, None] * vy)
        ang = np.where(ang < -1e-12, ang + two_pi, np.maximum(ang, 0.0))
        ang = np.where(ok, ang, np.inf)
        amin = ang.min(axis=1)
        tie = ang <= amin[:, None] + 1e-12
        nxt = np.argmax(np.where(tie & ok, d2, -1.0), axis=1)
        stop = ~np.isfinite(amin) | (nxt == start) | ~live
        adv = ~stop
        verts[rows[adv], nverts[adv]] = nxt[adv]
        nverts[adv] += 1
        ndx, ndy = X[rows, nxt] - cx, Y[rows, nxt] - cy
        dx = np.where(adv, ndx, dx)
        dy = np.where(adv, ndy, dy)
        cur = np.where(adv, nxt, cur)
        live &= adv
    return [Pp[g, verts[g, : nverts[g]]] for g in range(F)]


def distances_outside(points_xy: np.ndarray, hulls: list[np.ndarray]) -> np.ndarray:
    """(T,) :func:`distance_outside` of each frame's point from its hull, vectorised over frames."""
    T = len(hulls)
    out = np.full(T, np.inf)
    if T == 0:
        return out
    sizes = np.array([len(h) for h in hulls])
    m = int(sizes.max()) if T else 0
    if m == 0:
        return out
    poly = np.zeros((T, m, 2))
    for t, h in enumerate(hulls):
        if len(h):
            poly[t, : len(h)] = h
            poly[t, len(h) :] = h[-1]
    nxt = np.roll(poly, -1, axis=1)
    # the closing edge of a padded polygon runs from its last real vertex (repeated) to vertex 0
    p = np.asarray(points_xy, dtype=np.float64)[:, None, :]
    e = nxt - poly
    w = p - poly
    ee = np.einsum("tmk,tmk->tm", e, e)
    tt = np.clip(np.einsum("tmk,tmk->tm", w, e) / np.maximum(ee, 1e-18), 0.0, 1.0)
    dist = np.linalg.norm(w - tt[..., None] * e, axis=2).min(axis=1)
    cross = e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0]
    inside = np.all(cross >= 0.0, axis=1) & (sizes >= 3)
    out = np.where(inside, 0.0, dist)
    out[sizes == 0] = np.inf
    return out


__all__ = [
    "HULL_DECIMALS",
    "convex_hull_xy",
    "distance_outside",
    "distances_outside",
    "hulls_by_frame",
    "outside_offset",
    "runs_of_true",
]
