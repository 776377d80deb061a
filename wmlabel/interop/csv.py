"""Plain CSV: one row per frame, one header row naming every column (and so the quaternion order).

Columns::

    frame, time_s, root_pos_x_m, root_pos_y_m, root_pos_z_m,
    root_quat_w, root_quat_x, root_quat_y, root_quat_z,      # wxyz, root body -> world
    <joint>_joint_rad ...                                     # one per joint (MJCF name), profile order

World frame Z-up, metres, radians; numbers with 9 significant digits (float32 round-trips exactly).
The frame rate is ``1 / Δtime_s``; the clip id is the file name's stem.

Reading also accepts the headerless layout of BeyondMimic / LAFAN1 G1 CSVs
(``x, y, z, qx, qy, qz, qw`` — xyzw — then the joints in MuJoCo order); it needs the rate (``fps``).
"""

from __future__ import annotations

import csv as _csv
import io
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.interop import common as c
from wmlabel.motion import RobotMotion

FORMAT = "csv"
EXTENSION = ".csv"
ROOT_COLUMNS = [
    "root_pos_x_m",
    "root_pos_y_m",
    "root_pos_z_m",
    "root_quat_w",
    "root_quat_x",
    "root_quat_y",
    "root_quat_z",
]
JOINT_UNIT = "_rad"


def header(motion: RobotMotion) -> list[str]:
    return ["frame", "time_s", *ROOT_COLUMNS, *[n + JOINT_UNIT for n in c.mjcf_names(motion.joint_names)]]


def write(motion: RobotMotion, profile, path: Path) -> Path:
    T = motion.num_frames
    values = np.concatenate(
        [motion.time_s[:, None], motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad], axis=1
    )
    buf = io.StringIO()
    buf.write(",".join(header(motion)) + "\n")
    body = np.concatenate([np.arange(T)[:, None].astype(np.float64), values], axis=1)
    np.savetxt(buf, body, delimiter=",", fmt=["%d"] + ["%.9g"] * values.shape[1])
    wds.atomic_write_text(path, buf.getvalue())
    return path


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def read(path: Path, profile, fps: float | None = None) -> c.PeerMotion:
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except UnicodeDecodeError:
        raise InputError("is not a text CSV file", path) from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError("is empty", path)
    first = next(_csv.reader([lines[0]]))
    has_header = not all(_is_number(x) for x in first)
    rows = lines[1:] if has_header else lines
    if not rows:
        raise InputError("has a header but no frames", path)
    width = len(first)
    for i, row in enumerate(_csv.reader(rows)):
        if len(row) != width:
            line = i + (2 if has_header else 1)
            raise InputError(f"row {line} has {len(row)} columns, the {'header' if has_header else 'first row'} "
                             f"{width}: every row must give every column", path)
    try:
        data = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise InputError(f"has a row that is not numbers ({str(exc).splitlines()[0][:120]})", path) from None
    if has_header:
        return _read_named([h.strip() for h in first], data, path, fps)
    return _read_headerless(data, path, fps)


def _column_check(data: np.ndarray, names: list[str], path: Path) -> None:
    bad = ~np.isfinite(data)
    if bad.any():
        frame, col = (int(v) for v in np.argwhere(bad)[0])
        raise InputError(
            f"field '{names[col]}' has {int(bad[:, col].sum())} NaN/inf value(s), first at frame {frame}", path
        )


def _read_named(names: list[str], data: np.ndarray, path: Path, fps: float | None) -> c.PeerMotion:
    if data.shape[1] != len(names):
        raise InputError(f"rows have {data.shape[1]} columns, the header {len(names)}", path)
    if len(set(names)) != len(names):
        raise InputError("the header names a column twice", path)
    _column_check(data, names, path)
    col = {n: i for i, n in enumerate(names)}
    missing = [n for n in ROOT_COLUMNS if n not in col]
    if missing:
        raise InputError(f"header lacks the column(s) {missing}", path)
    joint_cols = [n for n in names if n not in set(ROOT_COLUMNS) | {"frame", "time_s"}]
    if not joint_cols:
        raise InputError("has no joint columns", path)
    if fps is not None:
        rate = c.check_fps(fps, path, "--fps")
    elif "time_s" in col and len(data) >= 2:
        t = data[:, col["time_s"]]
        dt = np.diff(t)
        if np.any(dt <= 0) or np.max(np.abs(dt - dt.mean())) > 1e-4 * max(dt.mean(), 1e-9) + 1e-6:
            raise InputError("field 'time_s' is not evenly spaced and increasing: frames must be regular", path)
        rate = float(np.round((len(t) - 1) / (t[-1] - t[0]), 6))
    else:
        raise InputError("cannot tell the frame rate (no 'time_s' column or a single frame); give --fps", path)
    quat = c.unit_quaternions(data[:, [col[n] for n in ROOT_COLUMNS[3:]]], "root_quat_wxyz", path)
    joints = [n[: -len(JOINT_UNIT)] if n.endswith(JOINT_UNIT) else n for n in joint_cols]
    return c.PeerMotion(
        fps=rate,
        joint_names=joints,
        root_pos_m=data[:, [col[n] for n in ROOT_COLUMNS[:3]]],
        root_quat_wxyz=quat,
        dof_pos_rad=data[:, [col[n] for n in joint_cols]],
        clip_id=path.stem,
    )


def _read_headerless(data: np.ndarray, path: Path, fps: float | None) -> c.PeerMotion:
    if fps is None:
        raise InputError(
            "has no header (BeyondMimic/LAFAN layout x,y,z,qx,qy,qz,qw,joints...); give the frame rate (--fps)", path
        )
    if data.shape[1] < 8:
        raise InputError(
            f"rows have {data.shape[1]} columns; a headerless motion CSV needs 7 root columns and the joints", path
        )
    names = ["x", "y", "z", "qx", "qy", "qz", "qw"] + [f"joint {i}" for i in range(data.shape[1] - 7)]
    _column_check(data, names, path)
    quat = rot.xyzw_to_wxyz(c.unit_quaternions(data[:, 3:7], "root quaternion (columns 4-7, xyzw)", path))
    return c.PeerMotion(
        fps=c.check_fps(fps, path, "--fps"),
        joint_names=None,
        root_pos_m=data[:, :3],
        root_quat_wxyz=quat,
        dof_pos_rad=data[:, 7:],
        clip_id=path.stem,
        notes=["headerless CSV read as x,y,z,qx,qy,qz,qw (xyzw), then joints"],
    )
