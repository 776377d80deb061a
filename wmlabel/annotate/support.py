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


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (m, 2) of (n, 2) points (Andrew's monotone chain).

    Points are rounded to 1 µm; collinear and duplicate points are dropped; 1 or 2 distinct
    points give themselves (a point or a segment), none an empty (0, 2) array. For many frames
    at once use :func:`hulls_by_frame`."""
    pts = np.round(np.asarray(points, dtype=np.float64).reshape(-1, 2), 6)
    if len(pts) == 0:
        return np.zeros((0, 2))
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


def load_shares(points_m: np.ndarray, normals: np.ndarray, com_m: np.ndarray, friction: float, regularization: float = 1e-3, bodies: np.ndarray | None = None) -> np.ndarray:
    """Quasi-static share of the vertical load carried at each contact point, (k,), summing to 1
    (all zeros when the contacts carry no vertical load at all).

    Solves  min_{λ ≥ 0} ‖A λ − b‖² + r ‖λ‖²  (:func:`ridge_nnls`): each point's force is a
    non-negative combination of the 4 edges n ± μ t₁, n ± μ t₂ of its linearised friction cone
    (μ = ``friction``); A maps the edge weights to the net force and the net moment about the CoM;
    b = (0, 0, 1, 0, 0, 0) is the support that balances gravity m·g at the CoM (forces in units of
    m·g). The ridge term r picks the most even of the many balancing solutions. With ``bodies``
    (k,) given, each point's cone edges are scaled by 1/√(points of its body): the ridge then
    weighs each *body's* total force alike, so how the load splits between bodies does not
    depend on how many contact points each has (a G1 sole gives 14, the pelvis 1)."""
    P = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    k = len(P)
    if k == 0:
        return np.zeros(0)
    N = N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
    t1, t2 = _tangents(N)
    mu = float(friction)
    gens = np.stack([N + mu * t1, N - mu * t1, N + mu * t2, N - mu * t2], axis=1)  # (k, 4, 3)
    if bodies is not None:
        gens = gens * _body_point_scale(np.zeros(k, dtype=np.int64), np.asarray(bodies))[:, None, None]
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


def _body_point_scale(owner: np.ndarray, bodies: np.ndarray) -> np.ndarray:
    """1/√n for each point, n = the number of points of the same (owner, body)."""
    body_idx = np.unique(bodies, return_inverse=True)[1].reshape(-1).astype(np.int64)
    key = np.asarray(owner, dtype=np.int64).reshape(-1) * (int(body_idx.max()) + 1) + body_idx
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    return 1.0 / np.sqrt(cnt[inv.reshape(-1)])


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
    pts = np.round(np.asarray(points_xy, dtype=np.float64), 6)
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
        same[1:] = (counts[1:] == counts[:-1]) & np.all(Pp[1:] == Pp[:-1], axis=(1, 2)) & (frames_present[1:] == frames_present[:-1] + 1)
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


def load_shares_batch(groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], friction: float, regularization: float = 1e-3) -> list[np.ndarray]:
    """:func:`load_shares` for many frames at once: ``groups`` = [(points (k,3), normals (k,3), com (3,))]."""
    if not groups:
        return []
    ks = np.array([len(g[0]) for g in groups])
    owner = np.repeat(np.arange(len(groups)), ks)
    P = np.concatenate([np.asarray(g[0], float).reshape(-1, 3) for g in groups])
    N = np.concatenate([np.asarray(g[1], float).reshape(-1, 3) for g in groups])
    C = np.stack([np.asarray(g[2], float) for g in groups])
    sh = load_shares_flat(P, N, owner, C, friction, regularization)
    return np.split(sh, np.cumsum(ks)[:-1])


def load_shares_flat(points_m: np.ndarray, normals: np.ndarray, owner: np.ndarray, com_m: np.ndarray, friction: float, regularization: float = 1e-3, max_iter: int = 60, bodies: np.ndarray | None = None) -> np.ndarray:
    """Per-point vertical load shares for many frames at once (see :func:`load_shares`).

    ``owner`` (n,) sorted: the frame (row of ``com_m`` (F, 3)) of each point; ``bodies`` (n,)
    optional, the body of each point (see :func:`load_shares`). The frames' dual
    Newton iterations (see :func:`ridge_nnls`) run side by side on zero-padded (F, 6, 4k) arrays;
    a padded column never becomes active, so each frame's answer is its own."""
    owner = np.asarray(owner, dtype=np.int64)
    n_pts = len(owner)
    F = len(com_m)
    if n_pts == 0 or F == 0:
        return np.zeros(n_pts)
    if regularization <= 0:
        out = np.zeros(n_pts)
        for f in range(F):
            sel = owner == f
            out[sel] = load_shares(points_m[sel], normals[sel], com_m[f], friction, regularization, None if bodies is None else np.asarray(bodies)[sel])
        return out
    counts = np.bincount(owner, minlength=F)
    kmax = int(counts.max())
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    pos = np.arange(n_pts) - starts[owner]
    P = np.zeros((F, kmax, 3))
    N = np.zeros((F, kmax, 3))
    N[..., 2] = 1.0
    valid = np.zeros((F, kmax), dtype=bool)
    P[owner, pos] = points_m
    nn = np.asarray(normals, dtype=np.float64)
    N[owner, pos] = nn / np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12)
    valid[owner, pos] = True
    W = np.ones((F, kmax))
    if bodies is not None:
        W[owner, pos] = _body_point_scale(owner, np.asarray(bodies))
    C = np.asarray(com_m, dtype=np.float64)
    # consecutive frames with the very same contacts and CoM (a held pose) share one solve
    same = np.zeros(F, dtype=bool)
    if F > 1:
        same[1:] = (counts[1:] == counts[:-1]) & np.all(P[1:] == P[:-1], axis=(1, 2)) & np.all(N[1:] == N[:-1], axis=(1, 2)) & np.all(C[1:] == C[:-1], axis=1) & np.all(W[1:] == W[:-1], axis=1)
    if same.any():
        new = np.flatnonzero(~same)
        src = np.searchsorted(new, np.maximum.accumulate(np.where(same, 0, np.arange(F))))
        sub = _shares_padded(P[new], N[new], valid[new], C[new], friction, regularization, max_iter, W[new])
        return sub[src][owner, pos]
    return _shares_padded(P, N, valid, C, friction, regularization, max_iter, W)[owner, pos]


def _shares_padded(P: np.ndarray, N: np.ndarray, valid: np.ndarray, C: np.ndarray, friction: float, regularization: float, max_iter: int, W: np.ndarray | None = None) -> np.ndarray:
    """(F, k) vertical load shares of padded contact sets; see :func:`load_shares_flat`."""
    F, kmax = valid.shape
    t1, t2 = _tangents(N.reshape(-1, 3))
    t1, t2 = t1.reshape(F, kmax, 3), t2.reshape(F, kmax, 3)
    mu = float(friction)
    gens = np.stack([N + mu * t1, N - mu * t1, N + mu * t2, N - mu * t2], axis=2)  # (F, k, 4, 3)
    gens = gens * (valid if W is None else valid * W)[:, :, None, None]
    r_arm = (P - C[:, None, :])[:, :, None, :]
    mom = np.cross(np.broadcast_to(r_arm, gens.shape), gens) / _MOMENT_SCALE_M
    A = np.concatenate([gens, mom], axis=3).reshape(F, kmax * 4, 6).transpose(0, 2, 1)  # (F, 6, n)
    b = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    r = float(regularization)
    step = 8
    if F > 2 * step:
        # warm start: solve every 8th frame from scratch, start the others from the dual solution
        # of the anchor before them (poses change little in 8 frames, Newton then needs 1–3 steps)
        anchors = np.arange(0, F, step)
        y_a = _dual_newton(A[anchors], np.tile(b, (len(anchors), 1)), b, r, max_iter)
        y = _dual_newton(A, y_a[np.arange(F) // step], b, r, max_iter)
    else:
        y = _dual_newton(A, np.tile(b, (F, 1)), b, r, max_iter)
    lam = np.maximum(np.einsum("fin,fi->fn", A, y), 0.0) / r  # (F, n)
    fz = (lam.reshape(F, kmax, 4) * gens[..., 2]).sum(axis=2)
    fz = np.maximum(fz, 0.0) * valid
    tot = fz.sum(axis=1, keepdims=True)
    return np.where(tot > 1e-9, fz / np.maximum(tot, 1e-300), 0.0)


def _dual_newton(A: np.ndarray, y0: np.ndarray, b: np.ndarray, r: float, max_iter: int) -> np.ndarray:
    """Damped semi-smooth Newton on the dual φ(y) of :func:`ridge_nnls`, batched: A (F, m, n), y0 (F, m).

    Stops per frame when ‖∇φ‖² < 1e-20 (shares then exact to ~1e-9); batched matmuls throughout."""
    F, m, _ = A.shape
    eye = np.eye(m)
    y = np.array(y0, dtype=np.float64, copy=True)

    def phi(Al, yl):
        z = np.maximum(np.matmul(yl[:, None, :], Al)[:, 0, :], 0.0)
        return 0.5 * np.einsum("fi,fi->f", yl, yl) + 0.5 * np.einsum("fn,fn->f", z, z) / r - yl @ b

    fval = phi(A, y)
    idx = np.arange(F)
    for _ in range(max_iter):
        Al, yl = A[idx], y[idx]
        z = np.matmul(yl[:, None, :], Al)[:, 0, :]
        za = np.maximum(z, 0.0)
        g = yl + np.matmul(Al, za[:, :, None])[:, :, 0] / r - b
        keep = np.einsum("fi,fi->f", g, g) >= 1e-20
        if not keep.all():
            idx, Al, yl, g, z = idx[keep], Al[keep], yl[keep], g[keep], z[keep]
        if len(idx) == 0:
            break
        Aa = Al * (z > 0.0)[:, None, :]
        H = eye + np.matmul(Aa, Aa.transpose(0, 2, 1)) / r
        d = -np.linalg.solve(H, g[..., None])[..., 0]
        gd = np.einsum("fi,fi->f", g, d)
        t = np.ones(len(idx))
        f0 = fval[idx]
        for _ls in range(30):
            yn = yl + t[:, None] * d
            fn = phi(Al, yn)
            ok = (fn <= f0 + 1e-4 * t * gd) | (t < 1e-8)
            if ok.all():
                break
            t = np.where(ok, t, 0.5 * t)
        y[idx] = yn
        fval[idx] = fn
    return y
