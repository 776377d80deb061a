"""Robot profiles: the built-in Unitree G1 (23 and 29 DOF) and user-registered robots.

>>> from wmlabel.robots import get_profile
>>> g1 = get_profile("g1_23dof")
>>> g1.num_dof
23
"""

from __future__ import annotations

import functools
from pathlib import Path

from wmlabel.errors import InputError
from wmlabel.robots.profile import FootSpec, MotorSpec, RobotProfile, load_profile

DEFAULT_PROFILE = "g1_23dof"
_HERE = Path(__file__).parent
_BUILTIN = {"g1_23dof": _HERE / "g1_23dof.toml", "g1_29dof": _HERE / "g1_29dof.toml"}
_REGISTERED: dict[str, RobotProfile] = {}


def register_profile(toml_path: str | Path, mjcf_path: str | Path | None = None) -> RobotProfile:
    """Register a robot from a profile TOML (and optionally an MJCF path overriding the TOML's ``mjcf``)."""
    profile = load_profile(toml_path, mjcf_path)
    _REGISTERED[profile.name] = profile
    return profile


@functools.cache
def _builtin(name: str) -> RobotProfile:
    return load_profile(_BUILTIN[name])


def get_profile(name_or_path: str | Path = DEFAULT_PROFILE) -> RobotProfile:
    """A profile by name (built-in or registered) or by the path of a profile TOML."""
    key = str(name_or_path)
    if key in _REGISTERED:
        return _REGISTERED[key]
    if key in _BUILTIN:
        return _builtin(key)
    if key.endswith(".toml"):
        return register_profile(key)
    raise InputError(f"unknown robot profile '{key}' (known: {', '.join(list_profiles())}; or give a profile .toml)")


def list_profiles() -> list[str]:
    return sorted(set(_BUILTIN) | set(_REGISTERED))


__all__ = [
    "DEFAULT_PROFILE",
    "FootSpec",
    "MotorSpec",
    "RobotProfile",
    "get_profile",
    "list_profiles",
    "load_profile",
    "register_profile",
]
