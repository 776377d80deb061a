"""Support: the polygon S(t), whether P(t) ∈ S(t), and the quasi-static load share of each contact.

Frames: world, Z-up, metres. P(t) is the CoM projected along gravity (−z), i.e. its x, y.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from wmlabel.geometry import convex_hull_xy, distance_outside, distances_outside, hulls_by_frame

# Moments are divided by this length so that force and moment residuals weigh alike (forces are in
# units of m·g, moments in m·g·m): a 0.1 m lever imbalance costs as much as a 1.0·m·g force one.
_MOMENT_SCALE_M = 0.1


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents orthogonal to each unit normal in ``n`` (k, 3)."""
    helper = np.where(np.abs(n[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def load_shares(
    points_m: np.ndarray,
    normals: np.ndarray,
    com_m: np.ndarray,
    friction: float,
    regularization: float = 1e-3,
    bodies: np.ndarray | None = None,
) -> np.ndarray:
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


def ridge_nnls(A: np.ndarray, b: np.ndarray, regularization: float) -> np.ndarray:
    """argmin_{x ≥ 0} ‖A x − b‖² + r ‖x‖² by ``scipy.optimize.nnls`` on the stacked system [A; √r I] x ≈ [b; 0].

    The reference for the batched dual Newton solver of :func:`load_shares_flat` (``bench/annotate.py`` times
    both; one frame at a time scipy is the faster of the two)."""
    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = A.shape[1]
    if regularization <= 0:
        return nnls(A, b, maxiter=50 * n)[0]
    stacked = np.vstack([A, np.sqrt(float(regularization)) * np.eye(n)])
    return nnls(stacked, np.r_[b, np.zeros(n)], maxiter=50 * n)[0]


# ----------------------------------------------------------------------------- batched, over frames


def load_shares_batch(
    groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], friction: float, regularization: float = 1e-3
) -> list[np.ndarray]:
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


def load_shares_flat(
    points_m: np.ndarray,
    normals: np.ndarray,
    owner: np.ndarray,
    com_m: np.ndarray,
    friction: float,
    regularization: float = 1e-3,
    max_iter: int = 60,
    bodies: np.ndarray | None = None,
) -> np.ndarray:
    """Per-point vertical load shares for many frames at once (see :func:`load_shares`).

    ``owner`` (n,) sorted: the frame (row of ``com_m`` (F, 3)) of each point; ``bodies`` (n,)
    optional, the body of each point (see :func:`load_shares`). The frames' dual
    Newton iterations (:func:`_dual_newton`) run side by side on zero-padded (F, 6, 4k) arrays;
    a padded column never becomes active, so each frame's answer is its own: :func:`ridge_nnls` (scipy)
    frame by frame, which ``tests/test_annotate_support.py`` checks and ``bench/annotate.py`` times."""
    owner = np.asarray(owner, dtype=np.int64)
    n_pts = len(owner)
    F = len(com_m)
    if n_pts == 0 or F == 0:
        return np.zeros(n_pts)
    if regularization <= 0:
        out = np.zeros(n_pts)
        for f in range(F):
            sel = owner == f
            out[sel] = load_shares(
                points_m[sel],
                normals[sel],
                com_m[f],
                friction,
                regularization,
                None if bodies is None else np.asarray(bodies)[sel],
            )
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
        same[1:] = (
            (counts[1:] == counts[:-1])
            & np.all(P[1:] == P[:-1], axis=(1, 2))
            & np.all(N[1:] == N[:-1], axis=(1, 2))
            & np.all(C[1:] == C[:-1], axis=1)
            & np.all(W[1:] == W[:-1], axis=1)
        )
    if same.any():
        new = np.flatnonzero(~same)
        src = np.searchsorted(new, np.maximum.accumulate(np.where(same, 0, np.arange(F))))
        sub = _shares_padded(P[new], N[new], valid[new], C[new], friction, regularization, max_iter, W[new])
        return sub[src][owner, pos]
    return _shares_padded(P, N, valid, C, friction, regularization, max_iter, W)[owner, pos]


def _shares_padded(
    P: np.ndarray,
    N: np.ndarray,
    valid: np.ndarray,
    C: np.ndarray,
    friction: float,
    regularization: float,
    max_iter: int,
    W: np.ndarray | None = None,
) -> np.ndarray:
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
    """The ridge NNLS min_{x ≥ 0} ‖A x − b‖² + r ‖x‖² of many frames at once, in its m-dimensional dual
    (A (F, m, n) wide, m = 6; y0 (F, m) the start): with y = b − A x the optimality conditions give
    x = max(0, Aᵀy) / r and F(y) = y + A max(0, Aᵀy) / r − b = 0, the gradient of the convex
    piecewise-quadratic φ(y) = ½‖y‖² + ‖max(0, Aᵀy)‖² / (2r) − bᵀy. Damped semi-smooth Newton on φ
    converges in a few 6 × 6 solves per frame. Returns the dual solutions y (F, m).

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


__all__ = [
    "convex_hull_xy",
    "distance_outside",
    "distances_outside",
    "hulls_by_frame",
    "load_shares",
    "load_shares_batch",
    "load_shares_flat",
    "ridge_nnls",
]
