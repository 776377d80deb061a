"""The static world of a recording: Z-up view coordinates, the ground slab and the scene's boxes (world frame, m)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from wmlabel.rotations import wxyz_to_xyzw
from wmlabel.viz.rerun_base import entity_path

GROUND_RGBA = (205, 205, 200, 255)
SCENE_RGBA = (190, 150, 100, 255)


def log_world(rec: rr.RecordingStream) -> None:
    """Declare the world frame: right-handed, Z up."""
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def log_scene(
    rec: rr.RecordingStream,
    scene,
    *,
    extent_m: float = 3.0,
    center_xy_m=(0.0, 0.0),
    offset_m=(0.0, 0.0, 0.0),
    entity: str = "world",
) -> None:
    """Static scene: the ground (a thin slab under z = 0 of ``extent_m`` side) and the scene's boxes.

    ``scene`` is a :class:`wmlabel.scene.Scene`, its dict, or None (ground only).
    """
    from wmlabel.scene import Scene

    if isinstance(scene, dict):
        scene = Scene.from_dict(scene)
    off = np.asarray(offset_m, dtype=np.float64)
    if scene is None or scene.ground:
        rec.log(
            f"{entity}/ground",
            rr.Boxes3D(
                centers=[[center_xy_m[0] + off[0], center_xy_m[1] + off[1], -0.005 + off[2]]],
                half_sizes=[[extent_m / 2, extent_m / 2, 0.005]],
                colors=[GROUND_RGBA],
                fill_mode="solid",
                labels=["ground"],
                show_labels=False,
            ),
            static=True,
        )
    if scene is None:
        return
    for b in scene.boxes:
        rec.log(
            entity_path(f"{entity}/scene", b.name),
            rr.Boxes3D(
                centers=[np.asarray(b.center_m) + off],
                half_sizes=[b.half_size_m],
                quaternions=[rr.Quaternion(xyzw=wxyz_to_xyzw(np.asarray(b.quat_wxyz)))],
                colors=[SCENE_RGBA],
                fill_mode="solid",
                labels=[f"{b.name} ({b.kind})"],
                show_labels=False,
            ),
            static=True,
        )
