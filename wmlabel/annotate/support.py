"""Support: the polygon S(t), whether P(t) ∈ S(t), and the quasi-static load share of each contact.

Frames: world, Z-up, metres. P(t) is the CoM projected along gravity (−z), i.e. its x, y.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import nnls

# Moments are divided by this length so that force and moment residuals weigh alike (forces are in
# units of m·g, moments in m·g·m): a 0.1 m lever imbalance costs as much as a 1.0·m·g force one.
_MOMENT_SCALE_M = 0.1


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


_DIRS = np.stack([np.cos(np.linspace(0, 2 * np.pi, 64, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 64, endpoint=False))], axis=1)


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (m, 2) of (n, 2) points, exact.

    Fast path: the points extreme along 64 directions are hull vertices, already in ccw order; if
    any point lies outside their polygon (a vertex with a very flat angle was missed), Andrew's
    monotone chain runs on the candidates plus those points. Points are rounded to 1 µm;
    collinear and duplicate points are dropped; 1 or 2 distinct points give themselves (a point
    or a segment), none an empty (0, 2) array."""
    pts = np.round(np.asarray(points, dtype=np.float64).reshape(-1, 2), 6)
    if len(pts) <= 2:
        return np.unique(pts, axis=0) if len(pts) else np.zeros((0, 2))
    idx = np.argmax(pts @ _DIRS.T, axis=0)
    keep = idx != np.roll(idx, 1)
    cand = idx[keep] if keep.any() else idx[:1]
    H = pts[cand]
    if len(H) >= 3:
        e = np.roll(H, -1, axis=0) - H
        w = pts[:, None, :] - H[None, :, :]
        cross = e[None, :, 0] * w[:, :, 1] - e[None, :, 1] * w[:, :, 0]
        if np.all(cross >= -1e-12):
            # drop exactly collinear candidates
            prev = np.roll(H, 1, axis=0)
            turn = (H[:, 0] - prev[:, 0]) * (np.roll(H, -1, axis=0)[:, 1] - prev[:, 1]) - (H[:, 1] - prev[:, 1]) * (np.roll(H, -1, axis=0)[:, 0] - prev[:, 0])
            return H[turn > 1e-15] if np.count_nonzero(turn > 1e-15) >= 3 else _monotone_chain(pts)
        return _monotone_chain(np.concatenate([H, pts[np.any(cross < -1e-12, axis=1)]]))
    return _monotone_chain(pts)


def _monotone_chain(pts: np.ndarray) -> np.ndarray:
    P = sorted(set(map(tuple, pts.tolist())))
    if len(P) <= 2:
        return np.array(P, dtype=np.float64)
    lower: list = []
    for p in P:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(P):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


def _seg_dist(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    ee = ex * ex + ey * ey
    t = 0.0 if ee < 1e-18 else min(1.0, max(0.0, (wx * ex + wy * ey) / ee))
    dx, dy = wx - t * ex, wy - t * ey
    return math.sqrt(dx * dx + dy * dy)


def distance_outside(point_xy, hull: np.ndarray) -> float:
    """How far ``point_xy`` lies outside a ccw convex polygon (m); 0 inside; inf for an empty one.

    A 1- or 2-point hull is a point or a segment: the distance to it."""
    n = len(hull)
    if n == 0:
        return float("inf")
    px, py = float(point_xy[0]), float(point_xy[1])
    H = hull.tolist()
    if n == 1:
        return math.hypot(px - H[0][0], py - H[0][1])
    if n == 2:
        return _seg_dist(px, py, H[0][0], H[0][1], H[1][0], H[1][1])
    inside = True
    best = float("inf")
    for i in range(n):
        a, b = H[i], H[(i + 1) % n]
        if (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) < 0.0:
            inside = False
        best = min(best, _seg_dist(px, py, a[0], a[1], b[0], b[1]))
    return 0.0 if inside else best


def com_in_support(com_xy, hull: np.ndarray, tolerance_m: float) -> bool:
    """P(t) ∈ S(t): inside the hull or at most ``tolerance_m`` outside it; never inside an empty one."""
    return distance_outside(com_xy, hull) <= tolerance_m


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents orthogonal to each unit normal in ``n`` (k, 3)."""
    helper = np.where(np.abs(n[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def load_shares(points_m: np.ndarray, normals: np.ndarray, com_m: np.ndarray, friction: float, regularization: float = 1e-3) -> np.ndarray:
    """Quasi-static share of the vertical load carried at each contact point, (k,), summing to 1
    (all zeros when the contacts carry no vertical load at all).

    Solves  min_{λ ≥ 0} ‖A λ − b‖² + r ‖λ‖²  (:func:`ridge_nnls`): each point's force is a
    non-negative combination of the 4 edges n ± μ t₁, n ± μ t₂ of its linearised friction cone
    (μ = ``friction``); A maps the edge weights to the net force and the net moment about the CoM;
    b = (0, 0, 1, 0, 0, 0) is the support that balances gravity m·g at the CoM (forces in units of
    m·g). The ridge term r picks the most even of the many balancing solutions."""
    P = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    k = len(P)
    if k == 0:
        return np.zeros(0)
    N = N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
    t1, t2 = _tangents(N)
    mu = float(friction)
    gens = np.stack([N + mu * t1, N - mu * t1, N + mu * t2, N - mu * t2], axis=1)  # (k, 4, 3)
    gens = gens.reshape(-1, 3)
    r = np.repeat(P - np.asarray(com_m, dtype=np.float64)[None], 4, axis=0)
    moments = np.cross(r, gens) / _MOMENT_SCALE_M
    A = np.concatenate([gens.T, moments.T], axis=0)  # (6, 4k)
    b = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    lam = ridge_nnls(A, b, regularization)
    fz = (lam * gens[:, 2]).reshape(k, 4).sum(axis=1)
    fz = np.maximum(fz, 0.0)
    total = fz.sum()
    return fz / total if total > 1e-9 else np.zeros(k)


def ridge_nnls(A: np.ndarray, b: np.ndarray, regularization: float, max_iter: int = 100) -> np.ndarray:
    """argmin_{x ≥ 0} ‖A x − b‖² + r ‖x‖² for a wide A (m × n, m small: here 6).

    Solved in the m-dimensional dual: with y = b − A x the optimality conditions give
    x = max(0, Aᵀy) / r and F(y) = y + A max(0, Aᵀy) / r − b = 0, the gradient of the convex
    piecewise-quadratic φ(y) = ½‖y‖² + ‖max(0, Aᵀy)‖² / (2r) − bᵀy. Damped semi-smooth Newton on φ
    converges in a few 6 × 6 solves, far cheaper than an active-set NNLS over the n columns.
    With r = 0 it falls back to ``scipy.optimize.nnls``."""
    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if regularization <= 0:
        return nnls(A, b, maxiter=50 * A.shape[1])[0]
    r = float(regularization)
    m = A.shape[0]
    eye = np.eye(m)

    def phi(y):
        z = np.maximum(A.T @ y, 0.0)
        return 0.5 * y @ y + 0.5 * (z @ z) / r - b @ y

    y = b.copy()
    f = phi(y)
    for _ in range(max_iter):
        z = A.T @ y
        act = z > 0.0
        Aa = A[:, act]
        g = y + Aa @ z[act] / r - b
        if float(g @ g) < 1e-24:
            break
        d = -np.linalg.solve(eye + Aa @ Aa.T / r, g)
        gd = float(g @ d)
        t = 1.0
        while True:
            yn = y + t * d
            fn = phi(yn)
            if fn <= f + 1e-4 * t * gd or t < 1e-8:
                break
            t *= 0.5
        y, f = yn, fn
    return np.maximum(A.T @ y, 0.0) / r


# ----------------------------------------------------------------------------- batched, over frames

_NDIR = 64
_BDIRS = np.stack([np.cos(np.linspace(0, 2 * np.pi, _NDIR, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, _NDIR, endpoint=False))], axis=1)
_CHUNK_POINTS = 8192  # bounds the (points × directions) work arrays to a few MiB


def _cyclic_prev(keep: np.ndarray) -> np.ndarray:
    """For each position of each row, the last kept position strictly before it (cyclically)."""
    F, D = keep.shape
    pos = np.where(keep, np.arange(D)[None, :], -1)
    acc = np.maximum.accumulate(pos, axis=1)  # last kept at or before d
    last = acc[:, -1:]
    before = np.concatenate([np.broadcast_to(last, (F, 1)), acc[:, :-1]], axis=1)  # strictly before
    return np.where(before < 0, last, before)


def hulls_by_frame(points_xy: np.ndarray, frame: np.ndarray, num_frames: int) -> list[np.ndarray]:
    """The ccw convex hull of each frame's points (``frame`` sorted), vectorised over frames.

    The points extreme along 64 directions are hull vertices, already in ccw order; repeated and
    collinear ones are dropped. A frame where some point still lies outside that polygon (a vertex
    with an exterior angle under 5.6° was missed) is recomputed with :func:`convex_hull_xy`, so the
    result is exact."""
    out: list[np.ndarray] = [np.zeros((0, 2))] * num_frames
    if len(points_xy) == 0:
        return out
    pts_all = np.round(np.asarray(points_xy, dtype=np.float64), 6)
    frame = np.asarray(frame, dtype=np.int64)
    starts_all = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    ends_all = np.r_[starts_all[1:], len(pts_all)]
    # chunks of whole frames
    g0 = 0
    while g0 < len(starts_all):
        g1 = int(np.searchsorted(starts_all, starts_all[g0] + _CHUNK_POINTS, side="left"))
        g1 = max(g1, g0 + 1)
        lo, hi = starts_all[g0], ends_all[g1 - 1]
        _hull_chunk(pts_all[lo:hi], starts_all[g0:g1] - lo, frame[starts_all[g0:g1]], out)
        g0 = g1
    return out


def _hull_chunk(pts: np.ndarray, starts: np.ndarray, frames: np.ndarray, out: list) -> None:
    F = len(starts)
    counts = np.diff(np.r_[starts, len(pts)])
    group = np.repeat(np.arange(F), counts)
    proj = pts @ _BDIRS.T  # (N, D)
    best = np.maximum.reduceat(proj, starts, axis=0)
    is_best = proj >= best[group] - 1e-12
    cand = np.where(is_best, np.arange(len(pts))[:, None], np.iinfo(np.int64).max)
    arg = np.minimum.reduceat(cand, starts, axis=0)  # (F, D)
    keep = arg != np.roll(arg, 1, axis=1)
    single = ~keep.any(axis=1)  # all directions share one point
    keep[single, 0] = True
    # neighbours of each kept vertex among kept vertices (cyclic)
    prev_pos = _cyclic_prev(keep)
    next_pos = (D := keep.shape[1]) - 1 - _cyclic_prev(keep[:, ::-1])[:, ::-1]
    rows = np.arange(F)[:, None]
    V, Pv, Nv = pts[arg], pts[arg[rows, prev_pos]], pts[arg[rows, next_pos]]
    turn = (V[..., 0] - Pv[..., 0]) * (Nv[..., 1] - Pv[..., 1]) - (V[..., 1] - Pv[..., 1]) * (Nv[..., 0] - Pv[..., 0])
    nkeep = keep.sum(axis=1)
    strict = keep & ((turn > 1e-15) | (nkeep <= 2)[:, None])
    nstrict = strict.sum(axis=1)
    # compressed polygons (F, m) of the strict vertices in order, padded by repeating the last one
    order = np.argsort(~strict, axis=1, kind="stable")
    m = int(max(nstrict.max(), 1))
    sel = np.take_along_axis(arg, order[:, :m], axis=1)
    last = np.take_along_axis(sel, np.maximum(nstrict - 1, 0)[:, None], axis=1)
    sel = np.where(np.arange(m)[None, :] < nstrict[:, None], sel, last)
    poly = pts[sel]  # (F, m, 2)
    big3 = nstrict >= 3
    bad = (nkeep >= 3) & ~big3
    if big3.any():
        # every point of the frame on the left of (or on) each edge; the padding adds zero-length
        # edges and the closing edge last → first
        e = np.roll(poly, -1, axis=1) - poly
        w = pts[:, None, :] - poly[group]
        cross = e[group, :, 0] * w[:, :, 1] - e[group, :, 1] * w[:, :, 0]
        outside = np.any(cross < -1e-12, axis=1) & big3[group]
        bad |= np.bincount(group, weights=outside, minlength=F) > 0
    for g in range(F):
        t = int(frames[g])
        if bad[g]:
            out[t] = convex_hull_xy(pts[starts[g] : starts[g] + counts[g]])
        else:
            out[t] = poly[g, : max(nstrict[g], 1)]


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


def load_shares_batch(groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], friction: float, regularization: float = 1e-3, max_iter: int = 60) -> list[np.ndarray]:
    """:func:`load_shares` for many frames at once: ``groups`` = [(points (k,3), normals (k,3), com (3,))].

    The frames' dual Newton iterations (see :func:`ridge_nnls`) run side by side on zero-padded
    (F, 6, n) arrays; a padded column never becomes active, so each frame's answer is its own."""
    F = len(groups)
    if F == 0:
        return []
    if regularization <= 0:
        return [load_shares(p, n, c, friction, regularization) for p, n, c in groups]
    ks = np.array([len(g[0]) for g in groups])
    kmax = int(ks.max())
    if kmax == 0:
        return [np.zeros(0) for _ in groups]
    P = np.zeros((F, kmax, 3))
    N = np.zeros((F, kmax, 3))
    C = np.zeros((F, 3))
    valid = np.zeros((F, kmax), dtype=bool)
    for f, (p, n, c) in enumerate(groups):
        P[f, : len(p)] = p
        N[f, : len(p)] = n
        C[f] = c
        valid[f, : len(p)] = True
    N = N / np.maximum(np.linalg.norm(N, axis=2, keepdims=True), 1e-12)
    N[~valid] = (0.0, 0.0, 1.0)
    t1, t2 = _tangents(N.reshape(-1, 3))
    t1, t2 = t1.reshape(F, kmax, 3), t2.reshape(F, kmax, 3)
    mu = float(friction)
    gens = np.stack([N + mu * t1, N - mu * t1, N + mu * t2, N - mu * t2], axis=2)  # (F, k, 4, 3)
    gens = gens * valid[:, :, None, None]
    r_arm = (P - C[:, None, :])[:, :, None, :]
    mom = np.cross(np.broadcast_to(r_arm, gens.shape), gens) / _MOMENT_SCALE_M
    A = np.concatenate([gens, mom], axis=3).reshape(F, kmax * 4, 6).transpose(0, 2, 1)  # (F, 6, n)
    b = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    r = float(regularization)
    eye = np.eye(6)

    def phi(y):
        z = np.maximum(np.einsum("fin,fi->fn", A, y), 0.0)
        return 0.5 * np.einsum("fi,fi->f", y, y) + 0.5 * np.einsum("fn,fn->f", z, z) / r - y @ b

    y = np.tile(b, (F, 1))
    fval = phi(y)
    live = np.ones(F, dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(live)
        if len(idx) == 0:
            break
        Al, yl = A[idx], y[idx]
        z = np.einsum("fin,fi->fn", Al, yl)
        act = z > 0.0
        za = np.where(act, z, 0.0)
        g = yl + np.einsum("fin,fn->fi", Al, za) / r - b
        conv = np.einsum("fi,fi->f", g, g) < 1e-24
        live[idx[conv]] = False
        keep = ~conv
        idx, Al, yl, g, act = idx[keep], Al[keep], yl[keep], g[keep], act[keep]
        if len(idx) == 0:
            break
        Aa = Al * act[:, None, :]
        H = eye + np.einsum("fin,fjn->fij", Aa, Aa) / r
        d = -np.linalg.solve(H, g[..., None])[..., 0]
        gd = np.einsum("fi,fi->f", g, d)
        t = np.ones(len(idx))
        f0 = fval[idx]
        A_save = A
        for _ls in range(30):
            yn = yl + t[:, None] * d
            zn = np.maximum(np.einsum("fin,fi->fn", Al, yn), 0.0)
            fn = 0.5 * np.einsum("fi,fi->f", yn, yn) + 0.5 * np.einsum("fn,fn->f", zn, zn) / r - yn @ b
            ok = (fn <= f0 + 1e-4 * t * gd) | (t < 1e-8)
            if ok.all():
                break
            t = np.where(ok, t, 0.5 * t)
        A = A_save
        y[idx] = yn
        fval[idx] = fn
    lam = np.maximum(np.einsum("fin,fi->fn", A, y), 0.0) / r  # (F, n)
    fz = (lam.reshape(F, kmax, 4) * gens[..., 2]).sum(axis=2)
    fz = np.maximum(fz, 0.0) * valid
    tot = fz.sum(axis=1, keepdims=True)
    shares = np.where(tot > 1e-9, fz / np.maximum(tot, 1e-300), 0.0)
    return [shares[f, : ks[f]] for f in range(F)]
