"""Scenes: the ground plane plus oriented boxes (the paper approximates chairs, beds and walls by boxes).

A scene is plain data (:class:`Scene`, :class:`Box`) that serialises to the dict stored in a
labels file's ``metadata["scene"]``; :func:`build_spec` adds it to a robot's ``MjSpec`` so labelling,
the viewer and the simulator all use the same geometry.

Frames: ``frame = "robot"`` (default) means box poses are in the robot's world frame, where the
retargeted motion lives; ``frame = "human"`` means the scene was measured around the human recording
and must be mapped with the retarget's scale first (``wmlabel.scene.mapping``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from wmlabel.configio import config_from_dict
from wmlabel.errors import InputError
from wmlabel.rotations import quat_about, quat_to_matrix

# Collision filtering shared with the robot MJCF: robot geoms contype=1 conaffinity=2,
# scene geoms contype=2 conaffinity=1 → robot–scene contacts only.
SCENE_CONTYPE = 2
SCENE_CONAFFINITY = 1
GROUND_NAME = "ground"
_SCENE_KEYS = {"name", "frame", "ground", "friction", "source", "boxes"}


@dataclass
class Box:
    """An oriented box. ``center_m`` and ``quat_wxyz`` place it in the scene's frame (Z-up, metres)."""

    name: str
    center_m: list[float]
    half_size_m: list[float]
    quat_wxyz: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    kind: str = "box"  # chair | bed | wall | box | inferred
    evidence: dict | None = None  # for inferred boxes: body, duration, residual, confidence

    def __post_init__(self) -> None:
        self.center_m = [float(v) for v in self.center_m]
        self.half_size_m = [float(v) for v in self.half_size_m]
        q = np.asarray(self.quat_wxyz, dtype=np.float64)
        if len(self.center_m) != 3 or len(self.half_size_m) != 3 or q.shape != (4,):
            raise InputError(f"box '{self.name}': center_m and half_size_m need 3 values, quat_wxyz 4")
        if not all(np.isfinite(self.center_m)) or not all(np.isfinite(self.half_size_m)) or not np.all(np.isfinite(q)):
            raise InputError(f"box '{self.name}': values must be finite")
        if min(self.half_size_m) <= 0.0:
            raise InputError(f"box '{self.name}': half sizes must be positive, got {self.half_size_m}")
        n = float(np.linalg.norm(q))
        if n < 1e-9:
            raise InputError(f"box '{self.name}': quat_wxyz has zero norm")
        self.quat_wxyz = [float(v) for v in q / n]

    def rotation_matrix(self) -> np.ndarray:
        """(3, 3) box → scene frame rotation."""
        return quat_to_matrix(np.asarray(self.quat_wxyz, dtype=np.float64))

    def corners_m(self) -> np.ndarray:
        """(8, 3) corners in the scene frame."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        return np.asarray(self.center_m) + (signs * np.asarray(self.half_size_m)) @ self.rotation_matrix().T

    def top_height_m(self) -> float:
        return float(self.corners_m()[:, 2].max())


@dataclass
class Scene:
    """Ground plane (z = 0) plus boxes."""

    name: str = "flat"
    boxes: list[Box] = field(default_factory=list)
    frame: str = "robot"  # "robot" or "human"
    ground: bool = True
    friction: float = 1.0
    source: dict = field(default_factory=dict)  # preset name + params, file path, or "infer"

    def __post_init__(self) -> None:
        if self.frame not in ("robot", "human"):
            raise InputError(f"scene '{self.name}': frame must be 'robot' or 'human', got '{self.frame}'")
        names = [b.name for b in self.boxes]
        if len(set(names)) != len(names):
            raise InputError(f"scene '{self.name}': box names must be unique, got {names}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "frame": self.frame,
            "ground": self.ground,
            "friction": self.friction,
            "source": self.source,
            "boxes": [asdict(b) for b in self.boxes],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scene:
        """A scene from plain data (``to_dict``'s layout, a scene file); an unknown key, in the scene or in a box,
        is an :class:`InputError` naming it."""
        unknown = sorted(set(d) - _SCENE_KEYS)
        if unknown:
            raise InputError(f"unknown key '{unknown[0]}' in [scene] (known: {', '.join(sorted(_SCENE_KEYS))})")
        boxes = [config_from_dict(Box, b, where=f"boxes.{i}") for i, b in enumerate(d.get("boxes", []))]
        return cls(
            name=d.get("name", "scene"),
            boxes=boxes,
            frame=d.get("frame", "robot"),
            ground=bool(d.get("ground", True)),
            friction=float(d.get("friction", 1.0)),
            source=dict(d.get("source", {})),
        )

    def box(self, name: str) -> Box:
        for b in self.boxes:
            if b.name == name:
                return b
        raise KeyError(name)


def build_spec(profile, scene: Scene | None, *, robot_spec: mujoco.MjSpec | None = None) -> mujoco.MjSpec:
    """The robot of ``profile`` in ``scene``: ground plane and boxes added to a copy of the robot's spec.

    Scene geoms are named ``ground`` and ``scene/<box name>``; they are static (children of the world).
    """
    if scene is not None and scene.frame != "robot":
        raise InputError(
            f"scene '{scene.name}' is in the human frame: map it to the robot frame first (wmlabel.scene.mapping)"
        )
    spec = robot_spec if robot_spec is not None else profile.make_spec()
    world = spec.worldbody
    friction = scene.friction if scene is not None else 1.0
    if scene is None or scene.ground:
        world.add_geom(
            name=GROUND_NAME,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            rgba=[0.55, 0.55, 0.55, 1.0],
            contype=SCENE_CONTYPE,
            conaffinity=SCENE_CONAFFINITY,
            friction=[friction, 0.005, 0.0001],
        )
    if scene is not None:
        for b in scene.boxes:
            world.add_geom(
                name=f"scene/{b.name}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=b.half_size_m,
                pos=b.center_m,
                quat=b.quat_wxyz,
                rgba=[0.75, 0.6, 0.4, 1.0],
                contype=SCENE_CONTYPE,
                conaffinity=SCENE_CONAFFINITY,
                friction=[friction, 0.005, 0.0001],
            )
    return spec


def build_model(profile, scene: Scene | None) -> mujoco.MjModel:
    return build_spec(profile, scene).compile()


def scene_geom_ids(model: mujoco.MjModel) -> dict[int, str]:
    """Geom id → scene element name ('ground' or the box name) for the scene geoms of a built model."""
    out = {}
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name == GROUND_NAME:
            out[g] = GROUND_NAME
        elif name.startswith("scene/"):
            out[g] = name[len("scene/") :]
    return out


def quat_about_y(angle_rad: float) -> list[float]:
    """wxyz quaternion of a rotation by ``angle_rad`` about +y, as a box's ``quat_wxyz``."""
    return quat_about("y", angle_rad).tolist()


def quat_about_z(angle_rad: float) -> list[float]:
    """wxyz quaternion of a rotation by ``angle_rad`` about +z, as a box's ``quat_wxyz``."""
    return quat_about("z", angle_rad).tolist()
