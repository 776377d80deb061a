"""Retarget configuration: body map, weights, scale factors, solver settings (a TOML per robot)."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from wmlabel.errors import InputError

FRAMES = ("", "pelvis", "torso", "left_foot", "right_foot")


@dataclass(frozen=True)
class BodyTarget:
    body: str  # robot body
    human: str  # human (SMPL-named) joint
    frame: str  # orientation target kind, "" for none
    w1: tuple[float, float]  # stage-1 (position, orientation) weights
    w2: tuple[float, float]  # stage-2 weights


@dataclass
class RetargetConfig:
    bodies: list[BodyTarget]
    method: str = "dls"
    damping: float = 1e-3
    accel_weight: float = 0.1
    velocity_weight: float = 0.1
    root_prior_scale: float = 10.0
    contact_anchor_weight: float = 1000.0
    rest_weight: float = 0.003
    first_frame_rest_weight: float = 0.03
    limit_weight: float = 0.0
    limit_margin_rad: float = 0.1
    root_speed_factor: float = 1.0
    root_speed_margin_m_s: float = 0.5
    root_speed_window_s: float = 0.1
    floor_weight: float = 1e4
    stage1_iterations: int = 4
    stage2_iterations: int = 10
    first_frame_iterations: int = 60
    tolerance: float = 1e-6
    relative_tolerance: float = 1e-3
    stage1_skip_cost: float = 100.0
    mink_damping: float = 0.5
    mink_max_iterations: int = 50
    reference_height_m: float = 1.70
    root_xy: float = 0.80
    root_z: float = 0.84
    default_bone: float = 0.80
    bone_scales: dict[str, float] = field(default_factory=dict)
    stance_speed_m_s: float = 0.30
    stance_height_m: float = 0.06
    stance_release_speed_m_s: float = 0.60
    stance_release_height_m: float = 0.09
    stance_min_duration_s: float = 0.10
    stance_blend_s: float = 0.10
    keypoint_median_s: float = 0.15
    position_sigma_s: float = 0.02
    orientation_sigma_s: float = 0.01
    foot_turn_rate_max_rad_s: float = 8.0
    foot_lock: bool = True
    robot_sole_clearance_m: float = 0.0
    path: str | None = None

    def __post_init__(self):
        for k in (
            "damping",
            "accel_weight",
            "contact_anchor_weight",
            "rest_weight",
            "first_frame_rest_weight",
            "limit_weight",
            "limit_margin_rad",
            "root_speed_factor",
            "root_speed_margin_m_s",
            "root_speed_window_s",
            "velocity_weight",
            "root_prior_scale",
            "floor_weight",
            "tolerance",
            "relative_tolerance",
            "stance_min_duration_s",
            "stance_blend_s",
            "keypoint_median_s",
            "position_sigma_s",
            "orientation_sigma_s",
        ):
            if not getattr(self, k) >= 0.0:
                raise ValueError(f"retarget config: {k} must be >= 0, not {getattr(self, k)}")
        if self.stance_release_height_m < self.stance_height_m or self.stance_release_speed_m_s < self.stance_speed_m_s:
            raise ValueError("retarget config: stance release thresholds must not be below the landing thresholds")
        if self.foot_turn_rate_max_rad_s <= 0:
            raise ValueError("retarget config: foot_turn_rate_max_rad_s must be > 0")

    def bone_scale(self, joint: str) -> float:
        return float(self.bone_scales.get(joint, self.default_bone))

    def to_dict(self) -> dict:
        d = {k: copy.deepcopy(v) for k, v in self.__dict__.items() if k != "bodies"}
        d["bodies"] = [b.__dict__ | {"w1": list(b.w1), "w2": list(b.w2)} for b in self.bodies]
        return d


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config(path: str | Path, override: str | Path | None = None) -> RetargetConfig:
    """Read a retarget TOML; ``override`` (a user TOML) is merged over it key by key, and its
    ``[[body]]`` list, when present, replaces the default body map."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
        if override is not None:
            raw = _merge(raw, tomllib.loads(Path(override).read_text()))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"cannot read retarget config ({exc})", override or path) from None
    src = override or path
    sections = {k: raw.get(k, {}) for k in ("solver", "scale", "ground", "targets")}
    known = {f.name for f in fields(RetargetConfig)} - {"bodies", "bone_scales", "path"}
    for name, sec in sections.items():
        for k in sec:
            if k not in known and not (name == "scale" and k == "bones"):
                raise InputError(f"unknown key '{k}' in [{name}]", src)
    scale = sections["scale"]
    bodies = []
    for b in raw.get("body", []):
        try:
            bt = BodyTarget(
                str(b["body"]),
                str(b["human"]),
                str(b.get("frame", "")),
                tuple(map(float, b["w1"])),
                tuple(map(float, b["w2"])),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"bad [[body]] entry {b} ({exc})", src) from None
        if bt.frame not in FRAMES or len(bt.w1) != 2 or len(bt.w2) != 2:
            raise InputError(
                f"bad [[body]] entry for '{bt.body}': frame must be one of {FRAMES}, weights [position, orientation]",
                src,
            )
        bodies.append(bt)
    if not bodies:
        raise InputError("retarget config has no [[body]] entries", src)
    flat = {k: v for name, sec in sections.items() for k, v in sec.items() if not (name == "scale" and k == "bones")}
    try:
        cfg = RetargetConfig(
            bodies=bodies,
            bone_scales={k: float(v) for k, v in scale.get("bones", {}).items()},
            path=str(src),
            **{k: type(getattr(RetargetConfig, k))(v) for k, v in flat.items()},
        )
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc), src) from None
    if cfg.method not in ("dls", "mink"):
        raise InputError(f"solver.method must be 'dls' or 'mink', not '{cfg.method}'", src)
    return cfg


def default_config(profile, override: str | Path | None = None) -> RetargetConfig:
    path = profile.retarget_config_path
    if path is None or not Path(path).is_file():
        path = Path(__file__).with_name("g1_23dof.toml")
    return load_config(path, override)
