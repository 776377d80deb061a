"""Scene specs, scene files, mesh scenes and the human → robot mapping."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wmlabel.errors import InputError
from wmlabel.scene.io import load_scene, parse_params, save_scene
from wmlabel.scene.mapping import human_to_robot, retarget_scale
from wmlabel.scene.model import Box, Scene


def test_preset_specs_with_parameters():
    chair = load_scene("chair:seat_height_m=0.3")
    assert np.isclose(chair.box("seat").top_height_m(), 0.3)
    wall = load_scene("wall:distance_m=0.35,side=left")
    w = wall.box("wall")
    near_face_y = min(c[1] for c in w.corners_m())
    assert np.isclose(near_face_y, 0.35)
    bed = load_scene("bed:incline_deg=45")
    assert bed.source["params"]["incline_deg"] == 45.0
    assert load_scene("flat").boxes == []
    assert parse_params("a=1,b=x,c=true", "s") == {"a": 1.0, "b": "x", "c": True}


@pytest.mark.parametrize(
    "spec, words",
    [
        ("chair:seat_height_m=-0.2", "positive"),
        ("chair:height=0.3", "no parameter.*seat_height_m=0.25"),
        ("sofa", "neither a preset"),
        ("chair:seat_height_m", "name=value"),
        ("wall:side=up", "side"),
    ],
)
def test_bad_specs_fail_with_one_clear_line(spec, words):
    with pytest.raises(InputError, match=words) as exc:
        load_scene(spec)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_scene_files_round_trip(tmp_path, suffix):
    scene = load_scene("bed:incline_deg=45")
    path = save_scene(scene, tmp_path / f"bed{suffix}")
    back = load_scene(str(path))
    assert back.to_dict() == scene.to_dict()


def test_scene_file_with_negative_size_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n[[boxes]]\nname = "seat"\ncenter_m = [0, 0, 0.1]\nhalf_size_m = [0.2, -0.2, 0.1]\n')
    with pytest.raises(InputError) as exc:
        load_scene(str(p))
    assert str(p) in str(exc.value) and "positive" in str(exc.value)
    p2 = tmp_path / "broken.json"
    p2.write_text("{not json")
    with pytest.raises(InputError, match="not a valid scene file"):
        load_scene(str(p2))
    with pytest.raises(InputError, match="not found"):
        load_scene(str(tmp_path / "missing.toml"))


def test_mesh_scene_gives_one_oriented_box_per_component(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    a = trimesh.creation.box(extents=[0.4, 0.5, 0.3])
    a.apply_translation([-0.3, 0.0, 0.15])
    b = trimesh.creation.box(extents=[0.1, 2.0, 1.0])
    rot = trimesh.transformations.rotation_matrix(np.radians(30), [0, 0, 1])
    b.apply_transform(rot)
    b.apply_translation([1.0, 0.5, 0.5])
    path = tmp_path / "room.obj"
    trimesh.util.concatenate([a, b]).export(path)
    scene = load_scene(str(path))
    assert len(scene.boxes) == 2
    sizes = sorted(sorted(2 * np.asarray(bx.half_size_m)) for bx in scene.boxes)
    assert np.allclose(sizes[0], [0.1, 1.0, 2.0], atol=1e-3)  # the wall (sorted by smallest side)
    assert np.allclose(sizes[1], [0.3, 0.4, 0.5], atol=1e-3)  # the seat
    centers = sorted(tuple(np.round(bx.center_m, 3)) for bx in scene.boxes)
    assert np.allclose(centers[0], [-0.3, 0.0, 0.15], atol=1e-3) and np.allclose(centers[1], [1.0, 0.5, 0.5], atol=1e-3)
    # a Y-up export of the seat: its top ends up at z = 0.3
    c = trimesh.creation.box(extents=[0.4, 0.3, 0.5])
    c.apply_translation([0.0, 0.15, 0.0])
    ypath = tmp_path / "seat_yup.ply"
    c.export(ypath)
    ys = load_scene(f"{ypath}:up=y")
    assert np.isclose(ys.boxes[0].top_height_m(), 0.3, atol=1e-3)


def test_human_frame_scene_is_scaled_with_the_retarget_scale():
    human = Scene(
        name="h",
        frame="human",
        boxes=[Box(name="seat", center_m=[-0.5, 0.2, 0.225], half_size_m=[0.2, 0.2, 0.225], kind="chair")],
    )
    md = {"clip_id": "c", "retarget": {"scale": {"root_xy": 0.8, "root_z": 0.6}}}
    robot = human_to_robot(human, md)
    s = robot.box("seat")
    assert robot.frame == "robot"
    assert np.allclose(s.center_m, [-0.4, 0.16, 0.135]) and np.allclose(s.half_size_m, [0.16, 0.16, 0.135])
    assert np.isclose(s.top_height_m(), 0.45 * 0.6)
    assert retarget_scale({"retarget": {"root_scale": 0.9}}) == (0.9, 0.9)
    with pytest.raises(InputError, match="no retarget scale"):
        human_to_robot(human, {"clip_id": "c"})
    assert human_to_robot(robot, {}) is robot  # robot frame: used as is
    json.dumps(robot.to_dict())
