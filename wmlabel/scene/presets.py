"""Scene presets for the paper's conditions, in the robot frame.

The robot starts at the origin facing +x (left = +y), feet on the ground. Every preset is a pure
function of its parameters; ``Scene.source`` records the preset and parameters.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from wmlabel.errors import InputError
from wmlabel.scene.model import Box, Scene, quat_about_y, quat_about_z


def _positive(name: str, value: float) -> float:
    if not (value > 0 and math.isfinite(value)):
        raise InputError(f"scene preset parameter {name} must be positive, got {value}")
    return float(value)


def flat() -> Scene:
    """Ground plane only."""
    return Scene(name="flat", boxes=[], source={"preset": "flat", "params": {}})


def chair(
    seat_height_m: float = 0.25, seat_depth_m: float = 0.40, seat_width_m: float = 0.45, front_x_m: float = -0.05
) -> Scene:
    """A stool-like seat behind the robot: top face at ``seat_height_m``, front edge at ``front_x_m``."""
    h = _positive("seat_height_m", seat_height_m)
    d = _positive("seat_depth_m", seat_depth_m)
    w = _positive("seat_width_m", seat_width_m)
    seat = Box(
        name="seat", center_m=[front_x_m - d / 2.0, 0.0, h / 2.0], half_size_m=[d / 2.0, w / 2.0, h / 2.0], kind="chair"
    )
    return Scene(
        name="chair",
        boxes=[seat],
        source={
            "preset": "chair",
            "params": {"seat_height_m": h, "seat_depth_m": d, "seat_width_m": w, "front_x_m": front_x_m},
        },
    )


def bed(
    incline_deg: float = 0.0,
    height_m: float = 0.30,
    seat_depth_m: float = 0.35,
    back_length_m: float = 1.6,
    width_m: float = 1.0,
    front_x_m: float = -0.05,
    thickness_m: float = 0.08,
) -> Scene:
    """A bed with a raisable back: a flat seat part (top at ``height_m``) and a back surface hinged at the
    seat's rear edge, rising backwards at ``incline_deg`` (0 = flat bed, 90 = vertical back)."""
    if not (0.0 <= incline_deg <= 90.0):
        raise InputError(f"scene preset parameter incline_deg must be in [0, 90], got {incline_deg}")
    h = _positive("height_m", height_m)
    d = _positive("seat_depth_m", seat_depth_m)
    L = _positive("back_length_m", back_length_m)
    w = _positive("width_m", width_m)
    t = _positive("thickness_m", thickness_m)
    seat = Box(
        name="bed_seat",
        center_m=[front_x_m - d / 2.0, 0.0, h / 2.0],
        half_size_m=[d / 2.0, w / 2.0, h / 2.0],
        kind="bed",
    )
    theta = math.radians(incline_deg)
    q = quat_about_y(theta)
    rot = Box(name="_", center_m=[0, 0, 0], half_size_m=[1, 1, 1], quat_wxyz=q).rotation_matrix()
    hinge = np.array([front_x_m - d, 0.0, h])
    # the back's top face starts at the hinge (local +x end, top) and runs along local -x
    center = hinge + rot @ np.array([-L / 2.0, 0.0, -t / 2.0])
    back = Box(
        name="bed_back", center_m=center.tolist(), half_size_m=[L / 2.0, w / 2.0, t / 2.0], quat_wxyz=q, kind="bed"
    )
    boxes = [seat, back]
    return Scene(
        name="bed",
        boxes=boxes,
        source={
            "preset": "bed",
            "params": {
                "incline_deg": float(incline_deg),
                "height_m": h,
                "seat_depth_m": d,
                "back_length_m": L,
                "width_m": w,
                "front_x_m": front_x_m,
                "thickness_m": t,
            },
        },
    )


_SIDES = {"left": (0.0, 1.0), "right": (0.0, -1.0), "front": (1.0, 0.0), "back": (-1.0, 0.0)}


def wall(
    distance_m: float = 0.35, side: str = "left", height_m: float = 2.0, length_m: float = 2.0, thickness_m: float = 0.1
) -> Scene:
    """A vertical wall whose near face is ``distance_m`` from the robot's start position on ``side``."""
    if side not in _SIDES:
        raise InputError(f"scene preset parameter side must be one of {sorted(_SIDES)}, got '{side}'")
    dist = _positive("distance_m", distance_m)
    hgt = _positive("height_m", height_m)
    L = _positive("length_m", length_m)
    t = _positive("thickness_m", thickness_m)
    dx, dy = _SIDES[side]
    yaw = math.atan2(dy, dx)  # box local +x points away from the robot
    c = np.array([dx, dy]) * (dist + t / 2.0)
    box = Box(
        name="wall",
        center_m=[c[0], c[1], hgt / 2.0],
        half_size_m=[t / 2.0, L / 2.0, hgt / 2.0],
        quat_wxyz=quat_about_z(yaw),
        kind="wall",
    )
    return Scene(
        name="wall",
        boxes=[box],
        source={
            "preset": "wall",
            "params": {"distance_m": dist, "side": side, "height_m": hgt, "length_m": L, "thickness_m": t},
        },
    )


PRESETS = {"flat": flat, "chair": chair, "bed": bed, "wall": wall}


def preset(name: str, **params) -> Scene:
    """A preset by name: ``preset("chair", seat_height_m=0.3)``. Unknown parameters and values of
    the wrong type are an InputError listing the preset's parameters."""
    if name not in PRESETS:
        raise InputError(f"unknown scene preset '{name}' (presets: {', '.join(PRESETS)})")
    fn = PRESETS[name]
    defaults = {k: p.default for k, p in inspect.signature(fn).parameters.items()}
    listing = ", ".join(f"{k}={v}" for k, v in defaults.items()) or "none"
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise InputError(
            f"scene preset '{name}' has no parameter(s) {', '.join(unknown)} (its parameters, with defaults: {listing})"
        )
    return fn(**{k: _typed(name, k, v, defaults[k]) for k, v in params.items()})


def _typed(name: str, key: str, value, default):
    """``value`` as the type of the parameter's default: a finite number for numeric parameters,
    a string for text ones."""
    if isinstance(default, str):
        if not isinstance(value, str):
            raise InputError(f"scene preset '{name}': {key} must be text, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"scene preset '{name}': {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"scene preset '{name}': {key} must be a finite number, got {value!r}")
    return float(value)
