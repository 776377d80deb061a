"""Human-frame scenes → the robot's frame, with the scale the retargeter recorded.

Retargeting (``wmlabel.retarget``) scales the human root position about the world origin: x and y
by ``metadata["retarget"]["scale"]["root_xy"]``, z by ``["root_z"]`` (both already include the
height ratio g), and keeps the floor at z = 0. A scene measured around the human recording is
mapped the same way, so that a seat the human's pelvis reached is where the robot's pelvis goes:

    p_robot = S · p_human,   S = diag(root_xy, root_xy, root_z)

Box half sizes are stretched along each box axis by |S · axis| and the axes re-orthonormalised;
this is exact for boxes turned only about z (chairs, walls) and a close approximation for tilted
ones (a bed's back) when root_xy ≠ root_z. The retarget's ``ground_shift_m`` (a correction of the
IK's sole height) is not applied: furniture stands on the floor, which stays at z = 0.

Accepted metadata, first match wins: ``retarget.scale.{root_xy, root_z}``;
``retarget.scales.{root_xy, root_z}``; ``retarget.root_scale`` (one number for all axes).
"""

from __future__ import annotations

import numpy as np

from wmlabel.errors import InputError
from wmlabel.rotations import quat_from_matrix
from wmlabel.scene.model import Box, Scene


def retarget_scale(metadata: dict) -> tuple[float, float]:
    """(root_xy, root_z) from a robot motion's metadata; InputError when it records none."""
    rt = metadata.get("retarget") or {}
    for key in ("scale", "scales"):
        s = rt.get(key)
        if isinstance(s, dict) and "root_xy" in s and "root_z" in s:
            return _positive(s["root_xy"]), _positive(s["root_z"])
    if "root_scale" in rt:
        v = rt["root_scale"]
        if isinstance(v, (list, tuple)) and len(v) == 3:
            return _positive(v[0]), _positive(v[2])
        return _positive(v), _positive(v)
    raise InputError(
        f"clip '{metadata.get('clip_id')}': the scene is in the human frame but the motion's metadata records "
        "no retarget scale (metadata.retarget.scale.root_xy/root_z); give a robot-frame scene"
    )


def _positive(v) -> float:
    f = float(v)
    if not (np.isfinite(f) and f > 0):
        raise InputError(f"retarget scale must be positive, got {v!r}")
    return f


def scale_scene(scene: Scene, root_xy: float, root_z: float) -> Scene:
    """``scene`` with every box mapped by S = diag(root_xy, root_xy, root_z); frame set to robot."""
    S = np.diag([root_xy, root_xy, root_z])
    boxes = []
    for b in scene.boxes:
        R = b.rotation_matrix()
        axes = S @ R  # columns: the box axes after scaling
        stretch = np.linalg.norm(axes, axis=0)
        Q, _ = np.linalg.qr(axes)
        Q = Q * np.sign(np.einsum("ij,ij->j", Q, axes))[None, :]  # keep each axis' direction
        if np.linalg.det(Q) < 0:
            Q[:, 2] *= -1
        boxes.append(
            Box(
                name=b.name,
                center_m=(S @ np.asarray(b.center_m)).tolist(),
                half_size_m=(np.asarray(b.half_size_m) * stretch).tolist(),
                quat_wxyz=quat_from_matrix(Q).tolist(),
                kind=b.kind,
                evidence=b.evidence,
            )
        )
    source = dict(scene.source)
    source["mapped_from_human"] = {"root_xy": root_xy, "root_z": root_z}
    return Scene(
        name=scene.name, boxes=boxes, frame="robot", ground=scene.ground, friction=scene.friction, source=source
    )


def human_to_robot(scene: Scene, motion_metadata: dict) -> Scene:
    """Map a human-frame scene into the robot frame of the motion whose metadata is given;
    a robot-frame scene is returned unchanged."""
    if scene.frame == "robot":
        return scene
    xy, z = retarget_scale(motion_metadata)
    return scale_scene(scene, xy, z)
