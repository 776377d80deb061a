"""Support polygon, CoM-in-support and the quasi-static load shares."""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull

from wmlabel.annotate.support import (
    convex_hull_xy,
    distance_outside,
    distances_outside,
    hulls_by_frame,
    load_shares,
    load_shares_batch,
    ridge_nnls,
)


def _area(h):
    return 0.5 * float(np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])) if len(h) > 2 else 0.0


def test_hull_is_ccw_and_matches_qhull():
    rng = np.random.default_rng(0)
    for _ in range(50):
        pts = rng.normal(size=(rng.integers(3, 40), 2))
        h = convex_hull_xy(pts)
        ref = ConvexHull(pts)
        assert len(h) == len(ref.vertices)
        assert np.isclose(_area(h), ref.volume, rtol=1e-6)
        assert _area(h) > 0  # counter-clockwise


def test_batched_hulls_equal_single_hulls_including_degenerate_frames():
    rng = np.random.default_rng(1)
    T = 60
    frame = np.sort(rng.integers(0, T, size=T * 12))
    pts = np.round(rng.normal(size=(len(frame), 2)) * 3) / 3  # many duplicates and collinear points
    hb = hulls_by_frame(pts, frame, T + 2)
    for t in range(T + 2):
        hs = convex_hull_xy(pts[frame == t])
        assert len(hs) == len(hb[t]) and np.allclose(np.sort(hs, axis=0), np.sort(hb[t], axis=0))
    f = np.array([0, 1, 1, 2, 2, 2])
    p = np.array([[0, 0], [0, 0], [1, 0], [0, 0], [1, 0], [2, 0]], dtype=float)
    h = hulls_by_frame(p, f, 3)
    assert [len(x) for x in h] == [1, 2, 2]  # a point, a segment, a collinear triple → its ends


def test_distance_outside_polygon_segment_point_and_empty():
    sq = convex_hull_xy(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]))
    assert distance_outside((0.5, 0.5), sq) == 0.0
    assert np.isclose(distance_outside((1.3, 0.5), sq), 0.3)
    assert np.isclose(distance_outside((2.0, 2.0), sq), np.sqrt(2))
    seg = np.array([[0, 0], [1, 0.0]])
    assert np.isclose(distance_outside((0.5, 0.2), seg), 0.2)  # a 2-point hull is a segment, no inside
    assert np.isclose(distance_outside((3, 0), np.array([[0, 0.0]])), 3.0)
    assert distance_outside((0, 0), np.zeros((0, 2))) == np.inf
    hulls = [sq, seg, np.zeros((0, 2)), np.array([[0, 0.0]])]
    q = np.array([[1.3, 0.5], [0.5, 0.2], [0, 0], [3, 0]])
    assert np.allclose(distances_outside(q, hulls), [0.3, 0.2, np.inf, 3.0])


def test_ridge_nnls_matches_scipy_on_the_augmented_system():
    rng = np.random.default_rng(2)
    for _ in range(10):
        A = rng.normal(size=(6, 80))
        b = rng.normal(size=6)
        x = ridge_nnls(A, b, 1e-3)
        ref = nnls(np.vstack([A, np.sqrt(1e-3) * np.eye(80)]), np.r_[b, np.zeros(80)], maxiter=10000)[0]
        assert np.all(x >= 0) and np.allclose(x, ref, atol=1e-9)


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
