"""The quasi-static load shares, with scipy.optimize.nnls as the reference (hulls: tests/test_geometry.py)."""

from __future__ import annotations

import numpy as np

from wmlabel.annotate.support import load_shares, load_shares_batch, load_shares_flat, ridge_nnls


def test_ridge_nnls_solves_the_stacked_system():
    """ridge_nnls is scipy's nnls on [A; √r I] x ≈ [b; 0]: x ≥ 0 and the KKT conditions of the ridge problem hold."""
    rng = np.random.default_rng(2)
    for r in (1e-3, 1e-5):
        A = rng.normal(size=(6, 80))
        b = rng.normal(size=6)
        x = ridge_nnls(A, b, r)
        grad = A.T @ (A @ x - b) + r * x  # ½ the gradient of the objective
        assert np.all(x >= 0) and np.all(grad >= -1e-9) and np.allclose(grad[x > 1e-12], 0.0, atol=1e-9)


def test_batched_load_shares_match_scipy_frame_by_frame():
    """The batched dual-Newton path (all frames side by side, warm started) gives scipy's shares in every frame."""
    rng = np.random.default_rng(3)
    F, per = 40, 9
    owner = np.repeat(np.arange(F), per)
    pts = np.column_stack([rng.uniform(-0.2, 0.2, F * per), rng.uniform(-0.15, 0.15, F * per), np.zeros(F * per)])
    pts[::per, 2] = 0.45  # one raised contact per frame (a seat)
    nrm = np.tile([0.0, 0.0, 1.0], (F * per, 1)) + rng.normal(scale=0.05, size=(F * per, 3))
    com = np.column_stack([rng.uniform(-0.1, 0.1, F), rng.uniform(-0.05, 0.05, F), np.full(F, 0.7)])
    bodies = np.tile([0, 1, 1, 1, 1, 2, 2, 2, 2], F)
    for b in (None, bodies):
        fast = load_shares_flat(pts, nrm, owner, com, friction=0.6, regularization=1e-3, bodies=b)
        for f in range(F):
            sel = owner == f
            ref = load_shares(pts[sel], nrm[sel], com[f], 0.6, 1e-3, None if b is None else b[sel])  # scipy nnls
            assert np.allclose(fast[sel], ref, atol=1e-6), f


def test_load_shares_follow_the_lever_rule():
    up = np.array([[0, 0, 1.0]] * 2)
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    # CoM a quarter of the way from the first support: it carries three quarters of the weight
    sh = load_shares(pts, up, np.array([0.25, 0, 0.5]), friction=0.0, regularization=1e-6)
    assert np.allclose(sh, [0.75, 0.25], atol=1e-3)
    # a wall alone (horizontal normal, no friction) carries no vertical load
    wall = load_shares(
        np.array([[0.0, 0.3, 1.0], [0.0, 0, 0]]),
        np.array([[0, -1.0, 0], [0, 0, 1.0]]),
        np.array([0.0, 0.1, 0.8]),
        friction=0.0,
    )
    assert wall[0] < 1e-6 and np.isclose(wall[1], 1.0)
    # the split between bodies does not depend on how many points each reports: three supports in
    # a row (9, 1 and 9 points) under the CoM are indeterminate; the most even split is 1/3 each
    row = (
        [[0.0, y, 0] for y in np.linspace(-0.05, 0.05, 9)]
        + [[0.5, 0, 0]]
        + [[1.0, y, 0] for y in np.linspace(-0.05, 0.05, 9)]
    )
    many, up9 = np.array(row), np.tile([0, 0, 1.0], (19, 1))
    bodies = np.array(["a"] * 9 + ["c"] + ["b"] * 9)
    s_b = load_shares(many, up9, np.array([0.5, 0, 0.5]), friction=0.0, regularization=1e-4, bodies=bodies)
    assert np.allclose([s_b[:9].sum(), s_b[9], s_b[10:].sum()], 1 / 3, atol=0.01)
    s_p = load_shares(many, up9, np.array([0.5, 0, 0.5]), friction=0.0, regularization=1e-4)
    assert s_p[9] < 0.1  # a per-point ridge favours the bodies with many points
    # batched = one by one
    groups = [(pts, up, np.array([c, 0, 0.5])) for c in (0.1, 0.5, 0.9)]
    for a, (p, n, c) in zip(load_shares_batch(groups, 0.5), groups):
        assert np.allclose(a, load_shares(p, n, c, 0.5), atol=1e-9)
