"""Scene inference under a body that rests with its feet off the ground: a perch on a high stool."""

from __future__ import annotations

import numpy as np
import pytest

from wmlabel.annotate import annotate
from wmlabel.geometry import runs_of_true
from wmlabel.scene.infer import InferConfig, infer_scene
from wmlabel.scene.infer.kinematics import forward_kinematics
from wmlabel.testing.scripted import scripted_scene
from wmlabel.testing.stool import stool_motion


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
    assert seat.evidence["support"] == "slab"  # the shins hang under its top: no box down to the ground fits
    lab = annotate(m, g1, scene)
    runs = runs_of_true(lab.weightless_interval)
    assert len(runs) == 1
    a, b = runs[0]
    perch_a, perch_b = (int(x * m.fps) for x in m.metadata["scripted"]["perch_s"])
    assert a <= perch_a and b >= perch_b  # the whole perch is weightless
    truth = annotate(m, g1, scripted_scene(m)).weightless_interval
    inter = np.count_nonzero(truth & lab.weightless_interval)
    assert inter / np.count_nonzero(truth | lab.weightless_interval) > 0.9


def test_without_the_slab_the_perch_gets_no_seat(g1, perch):
    scene, _ = infer_scene(perch, g1, InferConfig(seat_slab_thickness_m=0.0))
    assert not [b for b in scene.boxes if b.evidence["role"] == "seat"]
