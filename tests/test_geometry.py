"""wmlabel.geometry: runs of True (half-open), convex hulls against scipy's Qhull, point–polygon offsets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from wmlabel.geometry import (
    convex_hull_xy,
    distance_outside,
    distances_outside,
    hulls_by_frame,
    outside_offset,
    runs_of_true,
)


def _area(h):
    return 0.5 * float(np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])) if len(h) > 2 else 0.0


@pytest.mark.parametrize(
    "mask, runs",
    [
        ([], []),
        ([0, 0, 0], []),
        ([1, 1, 1], [(0, 3)]),
        ([1, 0, 1, 1, 0], [(0, 1), (2, 4)]),
        ([0, 1, 1, 0, 0, 1], [(1, 3), (5, 6)]),
    ],
)
def test_runs_are_half_open(mask, runs):
    got = runs_of_true(np.array(mask, dtype=bool))
    assert got == runs
    m = np.array(mask, dtype=bool)
    for start, stop in got:  # mask[start:stop] is exactly the run
        assert m[start:stop].all() and (start == 0 or not m[start - 1]) and (stop == len(m) or not m[stop])
    assert all(isinstance(v, int) for r in got for v in r)


def test_hull_has_qhulls_vertices_ccw_from_the_lowest_leftmost():
    rng = np.random.default_rng(0)
    for _ in range(50):
        pts = rng.normal(size=(rng.integers(3, 40), 2))
        h = convex_hull_xy(pts)
        ref = ConvexHull(np.round(pts, 6))
        assert {tuple(p) for p in h} == {tuple(p) for p in np.round(pts, 6)[ref.vertices]}
        assert np.isclose(_area(h), ref.volume, rtol=1e-9) and _area(h) > 0  # counter-clockwise
        assert tuple(h[0]) == min(map(tuple, h))


def test_hull_of_degenerate_sets():
    assert convex_hull_xy(np.zeros((0, 2))).shape == (0, 2)
    assert np.array_equal(convex_hull_xy([[1.0, 2.0], [1.0, 2.0]]), [[1.0, 2.0]])
    assert np.array_equal(convex_hull_xy([[1.0, 0.0], [0.0, 0.0]]), [[0.0, 0.0], [1.0, 0.0]])
    line = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.5, 0.5]])
    assert np.array_equal(convex_hull_xy(line), [[0.0, 0.0], [2.0, 2.0]])  # collinear: the segment's ends
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [0.5, 0.5], [1, 1 + 1e-9]], dtype=float)
    assert np.array_equal(convex_hull_xy(square), [[0, 0], [1, 0], [1, 1], [0, 1]])  # edge point and 1 nm dropped


def test_batched_hulls_match_qhull_frame_by_frame():
    rng = np.random.default_rng(1)
    T = 60
    frame = np.sort(rng.integers(0, T, size=T * 12))
    pts = np.round(rng.normal(size=(len(frame), 2)) * 3) / 3  # many duplicates and collinear points
    hb = hulls_by_frame(pts, frame, T + 2)
    for t in range(T + 2):
        assert np.array_equal(hb[t], convex_hull_xy(pts[frame == t])), t
    f = np.array([0, 1, 1, 2, 2, 2])
    p = np.array([[0, 0], [0, 0], [1, 0], [0, 0], [1, 0], [2, 0]], dtype=float)
    assert [len(x) for x in hulls_by_frame(p, f, 3)] == [1, 2, 2]  # a point, a segment, a collinear triple


def test_offsets_and_distances_outside():
    sq = convex_hull_xy(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]))
    assert np.array_equal(outside_offset((0.5, 0.5), sq), [0.0, 0.0])
    assert np.allclose(outside_offset((1.3, 0.5), sq), [0.3, 0.0])
    assert np.isclose(distance_outside((2.0, 2.0), sq), np.sqrt(2))
    seg = np.array([[0, 0], [1, 0.0]])
    assert np.isclose(distance_outside((0.5, 0.2), seg), 0.2)  # a 2-point polygon is a segment, no inside
    assert np.isclose(distance_outside((3, 0), np.array([[0, 0.0]])), 3.0)
    assert outside_offset((0, 0), np.zeros((0, 2))) is None and distance_outside((0, 0), np.zeros((0, 2))) == np.inf
    hulls = [sq, seg, np.zeros((0, 2)), np.array([[0, 0.0]])]
    q = np.array([[1.3, 0.5], [0.5, 0.2], [0, 0], [3, 0]])
    assert np.allclose(distances_outside(q, hulls), [0.3, 0.2, np.inf, 3.0])
    assert np.allclose(
        distances_outside(q, hulls)[[0, 1, 3]],
        [distance_outside(p, h) for p, h in zip(q[[0, 1, 3]], [sq, seg, hulls[3]])],
    )
