"""In-memory motions: plain dataclasses of numpy arrays, and their conversion to and from Arrow tables.

Stages are pure functions over these objects; only the thin I/O layer touches Parquet
(:func:`save_robot_motion`, :func:`load_robot_motion`, ...). Every array is in the world frame,
Z-up, metres, radians, seconds; quaternions are wxyz.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from wmlabel import dataset as wds
from wmlabel.errors import InputError, SchemaError

# ------------------------------------------------------------------------- arrow helpers


_FLOAT32 = pa.float32()


def fixed_list_array(values: np.ndarray, dtype: pa.DataType = _FLOAT32) -> pa.FixedSizeListArray:
    """(T, ..., n) array → nested fixed-size lists (one level per trailing axis)."""
    v = np.ascontiguousarray(values)
    flat = pa.array(v.reshape(-1), type=dtype)
    arr: pa.Array = flat
    for size in reversed(v.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, int(size))
    return arr


def fixed_list_to_numpy(
    column: pa.ChunkedArray | pa.Array, shape_tail: tuple[int, ...], dtype=np.float64
) -> np.ndarray:
    """Inverse of :func:`fixed_list_array`."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    n = len(arr)
    for _ in shape_tail:
        arr = arr.flatten()
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=dtype).reshape((n,) + tuple(shape_tail))


def list_of_fixed(rows: list[np.ndarray], size: int) -> pa.ListArray:
    """Per-row variable-length lists of fixed-size float vectors."""
    offsets = np.zeros(len(rows) + 1, dtype=np.int32)
    offsets[1:] = np.cumsum([len(r) for r in rows])
    flat = (
        np.concatenate([np.asarray(r, dtype=np.float32).reshape(-1, size) for r in rows])
        if rows
        else np.zeros((0, size), np.float32)
    )
    inner = (
        fixed_list_array(flat.reshape(-1, size))
        if len(flat)
        else pa.FixedSizeListArray.from_arrays(pa.array([], pa.float32()), size)
    )
    return pa.ListArray.from_arrays(pa.array(offsets), inner)


def list_of_fixed_to_numpy(column: pa.ChunkedArray, size: int) -> list[np.ndarray]:
    arr = column.combine_chunks()
    offsets = arr.offsets.to_numpy()
    inner = fixed_list_to_numpy(arr.values, (size,))
    return [inner[offsets[i] : offsets[i + 1]] for i in range(len(arr))]


def _with_metadata(columns: dict[str, pa.Array], kind: str, metadata: dict) -> pa.Table:
    spec = wds.load_schema(kind)
    schema = spec.arrow_schema(wds.dims_from_metadata(metadata), metadata)
    return pa.Table.from_arrays([columns[f.name] for f in schema], schema=schema)


#: the farthest a recorded position may lie from the world origin (m): beyond it the numbers are no motion in metres
#: (a unit mix-up or a damaged file), and rotations built from them lose all precision
MAX_POSITION_M = 1.0e4


def check_positions(pos_m: np.ndarray, name: str, clip_id: str) -> None:
    """Refuse (:class:`InputError`) positions farther than :data:`MAX_POSITION_M` from the origin (NaNs are left to
    the finite checks of the stages)."""
    with np.errstate(invalid="ignore"):
        far = np.abs(pos_m) > MAX_POSITION_M
    if far.any():
        frame = int(np.argwhere(far)[0][0])
        worst = float(np.nanmax(np.abs(pos_m)))
        raise InputError(
            f"clip '{clip_id}': {name} reaches {worst:.3g} m from the origin (first at frame {frame}); positions "
            f"beyond {MAX_POSITION_M:g} m are not a motion in metres"
        )


def finite_difference(x: np.ndarray, fps: float) -> np.ndarray:
    """Time derivative along axis 0 by central differences (one-sided at the ends), per second."""
    if len(x) < 2:
        return np.zeros_like(x, dtype=np.float64)
    return np.gradient(np.asarray(x, dtype=np.float64), 1.0 / fps, axis=0)


# ------------------------------------------------------------------------- RobotMotion


@dataclass
class RobotMotion:
    """A robot clip: root pose and joint angles per frame, joints in ``joint_names`` order.

    ``metadata`` carries provenance, the stage history and stage facts (e.g. retarget's scale
    factors); the required keys are filled in by :meth:`to_table` when absent.
    """

    clip_id: str
    fps: float
    robot: str
    joint_names: list[str]
    root_pos_m: np.ndarray  # (T, 3) world
    root_quat_wxyz: np.ndarray  # (T, 4) root body -> world
    dof_pos_rad: np.ndarray  # (T, K)
    dof_vel_rad_s: np.ndarray | None = None  # (T, K); None = derive from positions
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.root_pos_m = np.asarray(self.root_pos_m, dtype=np.float64)
        self.root_quat_wxyz = np.asarray(self.root_quat_wxyz, dtype=np.float64)
        self.dof_pos_rad = np.asarray(self.dof_pos_rad, dtype=np.float64)
        if self.dof_vel_rad_s is None:
            self.dof_vel_rad_s = finite_difference(self.dof_pos_rad, self.fps)
        self.dof_vel_rad_s = np.asarray(self.dof_vel_rad_s, dtype=np.float64)
        T, K = len(self.root_pos_m), len(self.joint_names)
        for name, arr, shape in (
            ("root_pos_m", self.root_pos_m, (T, 3)),
            ("root_quat_wxyz", self.root_quat_wxyz, (T, 4)),
            ("dof_pos_rad", self.dof_pos_rad, (T, K)),
            ("dof_vel_rad_s", self.dof_vel_rad_s, (T, K)),
        ):
            if arr.shape != shape:
                raise SchemaError(f"clip '{self.clip_id}': {name} has shape {arr.shape}, expected {shape}")
        check_positions(self.root_pos_m, "root_pos_m", self.clip_id)

    @property
    def num_frames(self) -> int:
        return len(self.root_pos_m)

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.num_frames, dtype=np.float64) / self.fps

    def replace(self, **changes: Any) -> RobotMotion:
        return replace(self, **changes)

    def check_for(self, profile, min_frames: int = 1) -> None:
        """Refuse (:class:`InputError`) a clip that a stage cannot run on ``profile``: another robot or joint layout,
        fewer than ``min_frames`` frames, or non-finite root poses or joint angles."""
        if self.robot != profile.name or list(self.joint_names) != list(profile.joint_names):
            raise InputError(
                f"clip '{self.clip_id}' is for robot '{self.robot}' ({len(self.joint_names)} joints), "
                f"not '{profile.name}' ({profile.num_dof} joints)"
            )
        if self.num_frames < min_frames:
            have = "no frames" if self.num_frames == 0 else f"{self.num_frames} frame(s)"
            raise InputError(f"clip '{self.clip_id}' has {have}; at least {min_frames} needed")
        for name in ("root_pos_m", "root_quat_wxyz", "dof_pos_rad"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise InputError(f"clip '{self.clip_id}': {name} has non-finite values")

    def full_metadata(self, kind: str = "robot_motion") -> dict:
        md = dict(self.metadata)
        md.update(
            schema=kind,
            schema_version=wds.load_schema(kind).version,
            robot=self.robot,
            joint_names=list(self.joint_names),
            fps=float(self.fps),
            clip_id=self.clip_id,
        )
        md.setdefault("source", {})
        md.setdefault("params", {})
        md.setdefault("stage_history", [])
        return md

    def columns(self) -> dict[str, pa.Array]:
        T = self.num_frames
        return {
            "clip_id": pa.array([self.clip_id] * T, pa.string()),
            "frame": pa.array(np.arange(T, dtype=np.int32)),
            "time_s": pa.array(self.time_s),
            "root_pos_m": fixed_list_array(self.root_pos_m),
            "root_quat_wxyz": fixed_list_array(self.root_quat_wxyz),
            "dof_pos_rad": fixed_list_array(self.dof_pos_rad),
            "dof_vel_rad_s": fixed_list_array(self.dof_vel_rad_s),
        }

    def to_table(self) -> pa.Table:
        return _with_metadata(self.columns(), "robot_motion", self.full_metadata())

    @classmethod
    def from_table(cls, table: pa.Table, metadata: dict) -> RobotMotion:
        K = len(metadata["joint_names"])
        return cls(
            clip_id=metadata["clip_id"],
            fps=float(metadata["fps"]),
            robot=metadata["robot"],
            joint_names=list(metadata["joint_names"]),
            root_pos_m=fixed_list_to_numpy(table.column("root_pos_m"), (3,)),
            root_quat_wxyz=fixed_list_to_numpy(table.column("root_quat_wxyz"), (4,)),
            dof_pos_rad=fixed_list_to_numpy(table.column("dof_pos_rad"), (K,)),
            dof_vel_rad_s=fixed_list_to_numpy(table.column("dof_vel_rad_s"), (K,)),
            metadata=metadata,
        )


# ------------------------------------------------------------------------- HumanMotion


@dataclass
class HumanMotion:
    """A human clip: global joint positions and orientations, world Z-up, metres, floor at z = 0."""

    clip_id: str
    fps: float
    joint_names: list[str]
    joint_parents: list[int]  # index of each joint's parent, -1 for the root
    joint_pos_m: np.ndarray  # (T, J, 3)
    joint_quat_wxyz: np.ndarray  # (T, J, 4)
    subject_height_m: float
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joint_pos_m = np.asarray(self.joint_pos_m, dtype=np.float64)
        self.joint_quat_wxyz = np.asarray(self.joint_quat_wxyz, dtype=np.float64)
        T, J = self.joint_pos_m.shape[:2] if self.joint_pos_m.ndim == 3 else (len(self.joint_pos_m), -1)
        if self.joint_pos_m.shape != (T, len(self.joint_names), 3) or self.joint_quat_wxyz.shape != (
            T,
            len(self.joint_names),
            4,
        ):
            raise SchemaError(
                f"clip '{self.clip_id}': joint arrays {self.joint_pos_m.shape} / {self.joint_quat_wxyz.shape} do not "
                f"match {len(self.joint_names)} joints"
            )
        check_positions(self.joint_pos_m, "joint_pos_m", self.clip_id)

    @property
    def num_frames(self) -> int:
        return len(self.joint_pos_m)

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.num_frames, dtype=np.float64) / self.fps

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    def full_metadata(self) -> dict:
        md = dict(self.metadata)
        md.update(
            schema="human_motion",
            schema_version=wds.load_schema("human_motion").version,
            joint_names=list(self.joint_names),
            joint_parents=list(map(int, self.joint_parents)),
            fps=float(self.fps),
            clip_id=self.clip_id,
            subject_height_m=float(self.subject_height_m),
        )
        md.setdefault("robot", None)
        md.setdefault("source", {})
        md.setdefault("params", {})
        md.setdefault("stage_history", [])
        return md

    def to_table(self) -> pa.Table:
        T = self.num_frames
        cols = {
            "clip_id": pa.array([self.clip_id] * T, pa.string()),
            "frame": pa.array(np.arange(T, dtype=np.int32)),
            "time_s": pa.array(self.time_s),
            "joint_pos_m": fixed_list_array(self.joint_pos_m),
            "joint_quat_wxyz": fixed_list_array(self.joint_quat_wxyz),
        }
        return _with_metadata(cols, "human_motion", self.full_metadata())

    @classmethod
    def from_table(cls, table: pa.Table, metadata: dict) -> HumanMotion:
        J = len(metadata["joint_names"])
        return cls(
            clip_id=metadata["clip_id"],
            fps=float(metadata["fps"]),
            joint_names=list(metadata["joint_names"]),
            joint_parents=list(metadata["joint_parents"]),
            joint_pos_m=fixed_list_to_numpy(table.column("joint_pos_m"), (J, 3)),
            joint_quat_wxyz=fixed_list_to_numpy(table.column("joint_quat_wxyz"), (J, 4)),
            subject_height_m=float(metadata["subject_height_m"]),
            metadata=metadata,
        )


# ------------------------------------------------------------------------- Labels


@dataclass
class Labels:
    """A labelled clip: the motion plus per-frame labels (see ``schemas/labels.json``)."""

    motion: RobotMotion
    contact_bodies: list[list[str]]
    contact_points_m: list[np.ndarray]  # per frame (n, 3)
    contact_normals: list[np.ndarray]  # per frame (n, 3)
    contact_point_bodies: list[list[str]]
    supporting_bodies: list[list[str]]
    com_pos_m: np.ndarray  # (T, 3)
    support_polygon_xy_m: list[np.ndarray]  # per frame (m, 2)
    com_in_support: np.ndarray  # (T,) bool
    weightless_interval: np.ndarray  # (T,) bool
    joint_active: np.ndarray  # (T, K) bool
    wm_target: np.ndarray  # (T, K) float
    metadata: dict = field(default_factory=dict)  # labels' own metadata (scene, params, summary)
    # the per-frame quantities before the contact hysteresis and the minimum durations (None: the same as the
    # filtered ones, as in files of schema 1.0 that lack these columns)
    contact_bodies_raw: list[list[str]] | None = None
    weightless_interval_raw: np.ndarray | None = None  # (T,) bool

    @property
    def com_xy_m(self) -> np.ndarray:
        return self.com_pos_m[:, :2]

    @property
    def num_frames(self) -> int:
        return self.motion.num_frames

    def full_metadata(self) -> dict:
        md = self.motion.full_metadata("labels")
        md.update(self.metadata)
        md.update(schema="labels", schema_version=wds.load_schema("labels").version)
        md.setdefault("scene", None)
        return md

    def to_table(self) -> pa.Table:
        cols = self.motion.columns()
        cols.update(
            contact_bodies=pa.array(self.contact_bodies, pa.list_(pa.string())),
            contact_bodies_raw=pa.array(
                self.contact_bodies if self.contact_bodies_raw is None else self.contact_bodies_raw,
                pa.list_(pa.string()),
            ),
            contact_points_m=list_of_fixed(self.contact_points_m, 3),
            contact_normals=list_of_fixed(self.contact_normals, 3),
            contact_point_bodies=pa.array(self.contact_point_bodies, pa.list_(pa.string())),
            supporting_bodies=pa.array(self.supporting_bodies, pa.list_(pa.string())),
            com_pos_m=fixed_list_array(self.com_pos_m),
            com_xy_m=fixed_list_array(self.com_pos_m[:, :2]),
            support_polygon_xy_m=list_of_fixed(self.support_polygon_xy_m, 2),
            com_in_support=pa.array(np.asarray(self.com_in_support, dtype=bool)),
            weightless_interval=pa.array(np.asarray(self.weightless_interval, dtype=bool)),
            weightless_interval_raw=pa.array(
                np.asarray(
                    self.weightless_interval if self.weightless_interval_raw is None else self.weightless_interval_raw,
                    dtype=bool,
                )
            ),
            joint_active=fixed_list_array(np.asarray(self.joint_active, dtype=bool), pa.bool_()),
            wm_target=fixed_list_array(self.wm_target),
        )
        return _with_metadata(cols, "labels", self.full_metadata())

    @classmethod
    def from_table(cls, table: pa.Table, metadata: dict) -> Labels:
        K = len(metadata["joint_names"])
        motion_md = {k: v for k, v in metadata.items()}
        motion = RobotMotion.from_table(table, motion_md)
        return cls(
            motion=motion,
            contact_bodies=table.column("contact_bodies").to_pylist(),
            contact_points_m=list_of_fixed_to_numpy(table.column("contact_points_m"), 3),
            contact_normals=list_of_fixed_to_numpy(table.column("contact_normals"), 3),
            contact_point_bodies=table.column("contact_point_bodies").to_pylist(),
            supporting_bodies=table.column("supporting_bodies").to_pylist(),
            com_pos_m=fixed_list_to_numpy(table.column("com_pos_m"), (3,)),
            support_polygon_xy_m=list_of_fixed_to_numpy(table.column("support_polygon_xy_m"), 2),
            com_in_support=np.asarray(table.column("com_in_support").to_numpy(zero_copy_only=False), dtype=bool),
            weightless_interval=np.asarray(
                table.column("weightless_interval").to_numpy(zero_copy_only=False), dtype=bool
            ),
            joint_active=fixed_list_to_numpy(table.column("joint_active"), (K,), dtype=bool),
            wm_target=fixed_list_to_numpy(table.column("wm_target"), (K,)),
            metadata={k: metadata[k] for k in ("scene", "params", "summary") if k in metadata},
            contact_bodies_raw=(
                table.column("contact_bodies_raw").to_pylist() if "contact_bodies_raw" in table.column_names else None
            ),
            weightless_interval_raw=(
                np.asarray(table.column("weightless_interval_raw").to_numpy(zero_copy_only=False), dtype=bool)
                if "weightless_interval_raw" in table.column_names
                else None
            ),
        )


# ------------------------------------------------------------------------- file I/O


def save_robot_motion(motion: RobotMotion, path: str | Path) -> Path:
    return wds.write_table(motion.to_table(), path, "robot_motion")


def load_robot_motion(path: str | Path) -> RobotMotion:
    """Read a ``robot_motion`` file (a ``labels`` file also gives its motion)."""
    table, md = wds.read_table(path)
    if md["schema"] not in ("robot_motion", "labels"):
        raise SchemaError(f"is a '{md['schema']}' file, expected robot_motion", path)
    return RobotMotion.from_table(table, md)


def save_human_motion(motion: HumanMotion, path: str | Path) -> Path:
    return wds.write_table(motion.to_table(), path, "human_motion")


def load_human_motion(path: str | Path) -> HumanMotion:
    table, md = wds.read_table(path, "human_motion")
    return HumanMotion.from_table(table, md)


def save_labels(labels: Labels, path: str | Path) -> Path:
    return wds.write_table(labels.to_table(), path, "labels")


def load_labels(path: str | Path) -> Labels:
    table, md = wds.read_table(path, "labels")
    return Labels.from_table(table, md)


def check_robot(metadata: dict, profile, path: str | Path | None = None) -> None:
    """Refuse a file written for another robot or another joint layout than ``profile``."""
    if metadata.get("robot") != profile.name or list(metadata.get("joint_names", [])) != list(profile.joint_names):
        raise SchemaError(
            f"was written for robot '{metadata.get('robot')}' with {len(metadata.get('joint_names', []))} joints, not "
            f"'{profile.name}' ({profile.num_dof} joints)",
            path,
        )


def metadata_json(md: dict) -> str:
    return json.dumps(md, indent=2, sort_keys=True)
