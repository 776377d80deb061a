"""Scene inference under a body that rests with its feet off the ground: a perch on a high stool."""

from __future__ import annotations

import numpy as np
import pytest

from wmlabel.annotate import annotate
from wmlabel.geometry import runs_of_true
from wmlabel.scene.infer import InferConfig, infer_scene
from wmlabel.scene.infer.kinematics import forward_kinematics
from wmlabel.testing.scripted import scripted_scene
from wmlabel.testing.stool import edge_perch_motion, stool_motion


def _top(box) -> float:
    return float(box.center_m[2] + box.half_size_m[2])


@pytest.fixture(scope="module")
def perch(g1):
    return stool_motion(g1, 0.60)


def test_the_scripted_perch_has_its_feet_off_the_ground(g1, perch):
    kin = forward_kinematics(perch, g1)
    mid = int(4.0 * perch.fps)
    soles = np.isin(kin.sample_geom, kin.sole_geoms)
    assert (kin.sample_pos_m[mid, soles, 2] - kin.sample_radius_m[soles]).min() > 0.25
    assert kin.body_pos_m[mid, kin.body_id("pelvis"), 2] > 0.65


@pytest.mark.parametrize("seat_height_m, knee_rad", [(0.60, 2.3), (0.65, 2.6)])
def test_a_high_stool_is_found_at_the_height_the_body_rests_on(g1, seat_height_m, knee_rad):
    m = stool_motion(g1, seat_height_m, knee_rad=knee_rad)
    scene, report = infer_scene(m, g1)
    roles = sorted(b.evidence["role"] for b in scene.boxes)
    assert roles == ["seat"], report  # no wall beside the arms, no back
    seat = scene.boxes[0]
    assert abs(_top(seat) - seat_height_m) < 0.02
    # feet off the ground: the seat is anchored on the buttocks, behind the shins that hang under its front
    assert seat.evidence["anchor"] == "buttocks"
    lab = annotate(m, g1, scene)
    runs = runs_of_true(lab.weightless_interval)
    assert len(runs) == 1
    a, b = runs[0]
    perch_a, perch_b = (int(x * m.fps) for x in m.metadata["scripted"]["perch_s"])
    assert a <= perch_a and b >= perch_b  # the whole perch is weightless
    truth = annotate(m, g1, scripted_scene(m)).weightless_interval
    inter = np.count_nonzero(truth & lab.weightless_interval)
    assert inter / np.count_nonzero(truth | lab.weightless_interval) > 0.9


def test_without_the_slab_or_the_buttocks_anchor_the_perch_gets_no_seat(g1, perch):
    scene, _ = infer_scene(perch, g1, InferConfig(seat_slab_thickness_m=0.0, perch_reach_m=0.0))
    assert not [b for b in scene.boxes if b.evidence["role"] == "seat"]


def test_without_the_slab_the_buttocks_anchor_still_finds_the_stool(g1, perch):
    scene, _ = infer_scene(perch, g1, InferConfig(seat_slab_thickness_m=0.0))
    (seat,) = [b for b in scene.boxes if b.evidence["role"] == "seat"]
    assert seat.evidence["anchor"] == "buttocks" and seat.evidence["support"] == "ground"
    assert abs(_top(seat) - 0.60) < 0.02


@pytest.fixture(scope="module")
def edge_perch(g1):
    return edge_perch_motion(g1)


def test_the_edge_perch_looks_like_a_retargeted_real_one(g1, edge_perch):
    m = edge_perch
    kin = forward_kinematics(m, g1)
    top = _top(scripted_scene(m).boxes[0])
    low = kin.sample_pos_m[..., 2] - kin.sample_radius_m
    lowest = {g: low[:, kin.sample_geom == kin.geom_names.index(g)].min(axis=1) for g in kin.geom_names}
    mid = int(4.0 * m.fps)
    soles = np.isin(kin.sample_geom, kin.sole_geoms)
    assert low[mid, soles].min() > 0.05  # feet off the ground
    assert 0.02 < lowest["pelvis"][0] - top < 0.06  # standing, the buttocks barely above the top
    pelvis_xy = kin.body_pos_m[:, kin.body_id("pelvis"), :2]
    assert np.linalg.norm(pelvis_xy[0] - pelvis_xy[mid]) < 0.15  # it stands almost where it rests
    assert top - lowest["right_thigh"][mid] > 0.08  # the thighs slope down to the knees
    assert top - 0.06 < lowest["right_hand"][mid] < top - 0.01  # the hand grips the edge, below the top
    assert (lowest["right_hip"][: int(m.fps)] < top - 0.05).all()  # standing, the hips are inside the stool


def test_a_perch_from_its_edge_is_found_on_the_buttocks(g1, edge_perch):
    m = edge_perch
    top = _top(scripted_scene(m).boxes[0])
    scene, report = infer_scene(m, g1)
    seats = [b for b in scene.boxes if b.evidence["role"] == "seat"]
    assert len(seats) == 1, report
    assert abs(_top(seats[0]) - top) < 0.02
    assert seats[0].evidence["anchor"] == "buttocks"
    lab = annotate(m, g1, scene)
    runs = runs_of_true(lab.weightless_interval)
    assert len(runs) == 1
    perch_a, perch_b = (int(x * m.fps) for x in m.metadata["scripted"]["perch_s"])
    assert runs[0][0] <= perch_a and runs[0][1] >= perch_b
    truth = annotate(m, g1, scripted_scene(m)).weightless_interval
    assert np.count_nonzero(truth & lab.weightless_interval) / np.count_nonzero(truth | lab.weightless_interval) > 0.9


@pytest.mark.parametrize("reach_m", [0.0, 1e-4])
def test_without_its_own_contact_tolerated_the_edge_perch_seat_sinks_to_the_hips(g1, edge_perch, reach_m):
    # 0: the lowest-point fit alone; 1e-4: the buttocks anchor, but the hips settling into the seat as the body
    # sinks onto it (outside the rest itself) count as a body passing through it
    scene, _ = infer_scene(edge_perch, g1, InferConfig(perch_reach_m=reach_m))
    top = _top(scripted_scene(edge_perch).boxes[0])
    seats = [b for b in scene.boxes if b.evidence["role"] == "seat"]
    assert all(abs(_top(b) - top) > 0.03 and "anchor" not in b.evidence for b in seats)
