"""Interchange with the formats robot-learning users already have (see ``docs/formats.md``).

>>> from wmlabel.interop import export_motion, import_motion
>>> export_motion(motion, profile, "mjlab-npz", "clip.npz")          # doctest: +SKIP
>>> motion = import_motion("clip.pkl", "gmr-pkl", profile)           # doctest: +SKIP

Formats: ``mjlab-npz`` (mjlab / BeyondMimic trackers; reading also takes holosoma's qpos layout),
``holosoma-npz`` (holosoma / IsaacLab-style: ``joint_pos`` = MuJoCo qpos, ``joint_vel`` = qvel),
``gmr-pkl`` (GMR retargeter output), ``csv`` (one row per frame, named columns). Imports map joints
by name (a ``_joint`` suffix is ignored), lock profile joints the file lacks and drop file joints the profile lacks,
with an :class:`InteropWarning` each; bad input raises :class:`~wmlabel.errors.InputError`
naming the file and the field, before anything is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.interop import common, gmr_pkl, holosoma_npz, mjlab_npz
from wmlabel.interop import csv as csv_format
from wmlabel.interop.common import InteropWarning, convert_motion, map_joints
from wmlabel.motion import RobotMotion

_MODULES = {m.FORMAT: m for m in (mjlab_npz, holosoma_npz, gmr_pkl, csv_format)}
FORMATS = tuple(_MODULES)
EXTENSIONS = {name: m.EXTENSION for name, m in _MODULES.items()}


def _module(fmt: str):
    if fmt not in _MODULES:
        raise InputError(f"unknown format '{fmt}' (known: {', '.join(FORMATS)})")
    return _MODULES[fmt]


def export_motion(motion: RobotMotion, profile, fmt: str, path: str | Path) -> Path:
    """Write ``motion`` as ``fmt`` to ``path`` (atomically). A motion in another joint layout than
    ``profile`` is converted by joint name first (e.g. 23 → 29 joints, the extra ones at 0). A clip with no frames,
    non-finite values or zero-norm root quaternions is an :class:`~wmlabel.errors.InputError`; nothing is written."""
    mod = _module(fmt)
    path = Path(path)
    motion = convert_motion(motion, profile)
    try:  # a clip of the profile's layout, with frames, finite root poses and joint angles
        motion.check_for(profile)
    except InputError as exc:
        raise InputError(f"{exc.problem}; nothing exported", path) from None
    if not np.all(np.isfinite(motion.dof_vel_rad_s)):  # written as joint_vel by every format
        raise InputError(f"clip '{motion.clip_id}': dof_vel_rad_s has non-finite values; nothing exported", path)
    norms = np.linalg.norm(motion.root_quat_wxyz, axis=1)
    if np.any(norms < 1e-6):
        raise InputError(
            f"clip '{motion.clip_id}': root_quat_wxyz has quaternions of zero norm; nothing exported", path
        )
    motion = motion.replace(root_quat_wxyz=motion.root_quat_wxyz / norms[:, None])
    return mod.write(motion, profile, path)


def import_motion(
    path: str | Path,
    fmt: str,
    profile,
    *,
    joint_names: list[str] | None = None,
    fps: float | None = None,
    clip_id: str | None = None,
) -> RobotMotion:
    """Read a peer file into a ``robot_motion`` of ``profile`` (joints mapped by name).

    ``joint_names`` names the file's joint columns when the file has no names (GMR pkl, headerless
    CSV) or overrides them; without it a file with no names must have as many columns as the MJCF
    has joints (or as the profile) and is read in MuJoCo order, with a warning. ``fps`` is used when
    the file has no rate. Warnings (locked/dropped joints) are issued as :class:`InteropWarning`
    and recorded in ``metadata["import"]["warnings"]``.
    """
    mod = _module(fmt)
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", path)
    peer = mod.read(path, profile, fps=fps)
    if peer.metadata and clip_id is None:
        clip_id = peer.metadata.get("clip_id")
    return common.to_robot_motion(peer, profile, path, fmt, clip_id=clip_id, joint_names=joint_names)


__all__ = ["EXTENSIONS", "FORMATS", "InteropWarning", "convert_motion", "export_motion", "import_motion", "map_joints"]
