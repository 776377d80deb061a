"""What the interchange formats share: the parsed peer motion, checks, joint mapping by name, kinematics.

A reader turns a peer file into a :class:`PeerMotion` (raw arrays, the file's own joint names
or none) after checking every field; :func:`to_robot_motion` maps it onto a profile by joint
name. A writer takes a :class:`~wmlabel.motion.RobotMotion` already in the profile's layout.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.log import WeightlessWarning, warn
from wmlabel.motion import RobotMotion, finite_difference
from wmlabel.robots.kinematics import replay

JOINT_SUFFIX = "_joint"
METADATA_FIELD = "weightless_metadata"  # extra key holding our metadata (JSON) in npz / pkl files


class InteropWarning(WeightlessWarning):
    """Something was changed to fit the profile (a joint locked or dropped, names assumed)."""


@dataclass
class PeerMotion:
    """A motion as read from a peer file, before mapping onto a profile (world Z-up, m, rad, wxyz)."""

    fps: float
    joint_names: list[str] | None  # the file's names (suffix and all) or None when the file has none
    root_pos_m: np.ndarray  # (T, 3)
    root_quat_wxyz: np.ndarray  # (T, 4), unit
    dof_pos_rad: np.ndarray  # (T, D) in the file's joint order
    dof_vel_rad_s: np.ndarray | None = None  # (T, D) or None (derive)
    metadata: dict | None = None  # our metadata when the file was written by weightless
    clip_id: str | None = None
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------- checks


def as_float_array(value, name: str, path: Path, ndim: int, last: int | None = None) -> np.ndarray:
    """A field as a float64 array of ``ndim`` dims (last axis ``last``), finite; InputError otherwise."""
    if value is None:
        raise InputError(f"field '{name}' is missing (None)", path)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"field '{name}' is not numeric", path) from None
    if arr.ndim != ndim or (last is not None and arr.shape[-1] != last):
        want = f"{ndim}-D" + (f" with last axis {last}" if last is not None else "")
        raise InputError(f"field '{name}' has shape {arr.shape}, expected {want}", path)
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)[0]
        raise InputError(f"field '{name}' has {int(bad.sum())} NaN/inf value(s), first at frame {int(where[0])}", path)
    return arr


def unit_quaternions(q: np.ndarray, name: str, path: Path) -> np.ndarray:
    """Normalise (..., 4) quaternions; a zero-norm one is an InputError naming the field and frame."""
    norms = np.linalg.norm(q, axis=-1)
    bad = norms < 1e-6
    if bad.any():
        where = np.argwhere(bad)[0]
        loc = f"frame {int(where[0])}" + (f", body {int(where[1])}" if len(where) > 1 else "")
        raise InputError(f"field '{name}' has {int(bad.sum())} quaternion(s) of zero norm, first at {loc}", path)
    return q / norms[..., None]


def check_fps(value, path: Path, name: str = "fps") -> float:
    """A file's frame rate: one finite positive number (a list of several rates is refused, not read as its first)."""
    try:
        rates = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"field '{name}' is not a number ({str(value)[:60]})", path) from None
    if rates.size != 1:
        raise InputError(f"field '{name}' must be one frame rate, got {rates.size} values {rates.tolist()[:4]}", path)
    fps = float(rates[0])
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"field '{name}' must be a positive frame rate, got {fps!r}", path)
    return fps


def check_frames(path: Path, **arrays: np.ndarray | None) -> int:
    """All arrays have the same number of frames (> 0); returns it."""
    lengths = {k: len(v) for k, v in arrays.items() if v is not None}
    T = next(iter(lengths.values()))
    if T == 0:
        raise InputError("has 0 frames", path)
    odd = {k: n for k, n in lengths.items() if n != T}
    if odd:
        raise InputError(f"fields disagree on the number of frames: {lengths}", path)
    return T


def names_list(value, name: str, path: Path) -> list[str]:
    try:
        names = [str(n) for n in np.asarray(value).reshape(-1).tolist()]
    except Exception:
        raise InputError(f"field '{name}' is not a list of names", path) from None
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"field '{name}' names {dup} more than once", path)
    return names


# ---------------------------------------------------------------------------- joint layout


def mjcf_names(names) -> list[str]:
    """The robot MJCF's joint names (``left_hip_pitch`` → ``left_hip_pitch_joint``): what every export that
    carries joint names writes, so they match the robot file and holosoma / mjlab configs; importers accept
    both spellings (:func:`strip_suffix`)."""
    return [n if n.endswith(JOINT_SUFFIX) else n + JOINT_SUFFIX for n in names]


def strip_suffix(name: str) -> str:
    """``left_knee_joint`` → ``left_knee`` (peer files name joints with the suffix, we do not)."""
    return name[: -len(JOINT_SUFFIX)] if name.endswith(JOINT_SUFFIX) else name


@functools.cache
def _mjcf_joint_order(mjcf_path: str) -> tuple[str, ...]:
    import mujoco

    m = mujoco.MjSpec.from_file(mjcf_path).compile()
    hinge = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in hinge]
    return tuple(m.joint(j).name for j in sorted(joints, key=lambda j: int(m.jnt_qposadr[j])))


def mjcf_joint_order(profile) -> tuple[str, ...]:
    """Every 1-DOF joint of the profile's MJCF (locked ones included) in MuJoCo's qpos order."""
    return _mjcf_joint_order(str(profile.mjcf_path))


def model_joint_order(profile) -> list[str]:
    """The profile's joints in the compiled model's qpos order (MuJoCo order, what peers write)."""
    return [n for _, n in sorted(zip(profile.qpos_adr.tolist(), profile.joint_names, strict=True))]


def assumed_joint_names(width: int, profile, path: Path, fmt: str) -> list[str]:
    """Names for a file that has none: MuJoCo order of the full MJCF or of the profile, by width."""
    full = mjcf_joint_order(profile)
    if width == len(full):
        names = list(full)
    elif width == profile.num_dof:
        names = model_joint_order(profile)
    else:
        raise InputError(
            f"{fmt} file has {width} joint columns and no joint names; expected {len(full)} (all joints of "
            f"{Path(profile.mjcf_path).name}) or {profile.num_dof} ({profile.name}); give the names (--joint-names)",
            path,
        )
    warn(
        f"{path}: no joint names in the file; assumed the {width} columns are {profile.name}'s MJCF joints "
        f"in MuJoCo order ({names[0]}, {names[1]}, ...)",
        category=InteropWarning,
        stacklevel=3,
    )
    return names


@dataclass
class JointMap:
    """How a file's joint columns land in a profile: ``dof[:, dst] = file[:, src]``."""

    src: np.ndarray
    dst: np.ndarray
    locked: list[str]  # profile joints absent from the file (held at 0, or the nearest limit)
    dropped: list[str]  # file joints the profile does not have (e.g. locked wrists)


def map_joints(file_names: list[str], profile, path: Path, field_name: str = "joint_names") -> JointMap:
    """Match a file's joint names (``_joint`` suffix optional) to the profile's, by name.

    Names that are no joint of the profile's MJCF at all are an InputError (a different robot or
    a typo); joints of the MJCF the profile does not use are dropped, profile joints the file
    lacks are locked; both with a warning.
    """
    stripped = [strip_suffix(n) for n in file_names]
    if len(set(stripped)) != len(stripped):
        dup = sorted({n for n in stripped if stripped.count(n) > 1})
        raise InputError(
            f"field '{field_name}' names the joints {dup} twice (with and without '{JOINT_SUFFIX}'?)", path
        )
    known = set(mjcf_joint_order(profile)) | set(profile.joint_names)
    unknown = [n for n, s in zip(file_names, stripped, strict=True) if s not in known]
    if unknown:
        raise InputError(
            f"field '{field_name}' has joint names unknown to {profile.name}: "
            f"{unknown[:6]}{' ...' if len(unknown) > 6 else ''}",
            path,
        )
    index = {s: i for i, s in enumerate(stripped)}
    src, dst, locked = [], [], []
    for k, name in enumerate(profile.joint_names):
        if name in index:
            src.append(index[name])
            dst.append(k)
        else:
            locked.append(name)
    dropped = [s for s in stripped if s not in set(profile.joint_names)]
    return JointMap(np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64), locked, dropped)


def to_robot_motion(
    peer: PeerMotion, profile, path: Path, fmt: str, clip_id: str | None = None, joint_names: list[str] | None = None
) -> RobotMotion:
    """Map a parsed peer motion onto ``profile`` by joint name; record provenance and warnings."""
    names = list(joint_names) if joint_names is not None else peer.joint_names
    D = peer.dof_pos_rad.shape[1]
    if names is None:
        names = assumed_joint_names(D, profile, path, fmt)
        peer.notes.append(f"joint names assumed: {profile.name} MuJoCo order")
    if len(names) != D:
        raise InputError(f"joint count mismatch: the motion has {D} joint columns but {len(names)} joint names", path)
    jm = map_joints(names, profile, path)
    T = peer.dof_pos_rad.shape[0]
    K = profile.num_dof
    locked_values = np.clip(0.0, profile.joint_limits_rad[:, 0], profile.joint_limits_rad[:, 1])
    dof = np.tile(locked_values, (T, 1))
    dof[:, jm.dst] = peer.dof_pos_rad[:, jm.src]
    if peer.dof_vel_rad_s is not None:
        vel = np.zeros((T, K))  # locked joints stand still
        vel[:, jm.dst] = peer.dof_vel_rad_s[:, jm.src]
    else:
        vel = finite_difference(dof, peer.fps)
    if jm.locked:
        _warn(peer, path, f"{len(jm.locked)} joint(s) of {profile.name} not in the file, locked at 0 rad: {jm.locked}")
    if jm.dropped:  # a dropped joint that never leaves 0 rad (its locked angle) loses nothing: no warning
        stripped = [strip_suffix(n) for n in names]
        moved = {n: float(np.max(np.abs(peer.dof_pos_rad[:, stripped.index(n)]))) for n in jm.dropped}
        if max(moved.values()) > 0.0:
            _warn(
                peer,
                path,
                f"{len(jm.dropped)} joint(s) not in {profile.name} dropped "
                f"(largest |angle| {max(moved.values()):.3g} rad): {jm.dropped}",
            )
    lim = profile.joint_limits_rad
    outside = (dof < lim[:, 0] - 1e-3) | (dof > lim[:, 1] + 1e-3)
    if outside.any():
        worst = [profile.joint_names[k] for k in np.flatnonzero(outside.any(axis=0))]
        _warn(
            peer,
            path,
            f"{int(outside.sum())} joint value(s) outside {profile.name}'s limits (kept; smoothing clips them): "
            f"{worst[:6]}",
        )

    clip = clip_id or peer.clip_id or path.stem
    md = _import_metadata(peer, profile, path, fmt, clip, names, jm)
    return RobotMotion(
        clip_id=clip,
        fps=peer.fps,
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=peer.root_pos_m,
        root_quat_wxyz=peer.root_quat_wxyz,
        dof_pos_rad=dof,
        dof_vel_rad_s=vel,
        metadata=md,
    )


def _import_metadata(
    peer: PeerMotion, profile, path: Path, fmt: str, clip: str, names: list[str], jm: JointMap
) -> dict:
    """The imported clip's metadata: the file's own (written by weightless) with an ``import`` stage added, or new
    metadata naming the file as the source; ``import`` records the file's joint names and what was changed."""
    source = {"file": str(path), "format": fmt, "sha256": wds.file_sha256(path)}
    facts = {
        **source,
        "file_joint_names": list(names),
        "locked_joints": jm.locked,
        "dropped_joints": jm.dropped,
        "warnings": list(peer.notes),
    }
    params = {"format": fmt, "robot": profile.name}
    if peer.metadata:  # written by weightless: keep its provenance and history
        md = wds.derive_metadata(peer.metadata, "robot_motion", "import", params, **{"import": facts})
    else:
        md = wds.new_metadata(
            "robot_motion",
            clip_id=clip,
            fps=peer.fps,
            joint_names=profile.joint_names,
            source=source,
            robot=profile.name,
            params=params,
            stage_history=[wds.stage_record("import", params)],
            **{"import": facts},
        )
    md.update(robot=profile.name, joint_names=list(profile.joint_names), fps=float(peer.fps), clip_id=clip)
    return md


def _warn(peer: PeerMotion, path: Path, text: str) -> None:
    peer.notes.append(text)
    warn(f"{path}: {text}", category=InteropWarning, stacklevel=3)


def convert_motion(motion: RobotMotion, profile) -> RobotMotion:
    """The same motion in another profile's joint layout (e.g. 23 → 29 joints: wrists at 0), by name."""
    if list(motion.joint_names) == list(profile.joint_names):
        return motion
    path = Path(motion.clip_id)
    jm = map_joints(list(motion.joint_names), profile, path)
    T = motion.num_frames
    dof = np.tile(np.clip(0.0, profile.joint_limits_rad[:, 0], profile.joint_limits_rad[:, 1]), (T, 1))
    vel = np.zeros((T, profile.num_dof))
    dof[:, jm.dst] = motion.dof_pos_rad[:, jm.src]
    vel[:, jm.dst] = motion.dof_vel_rad_s[:, jm.src]
    if jm.dropped:
        warn(f"clip '{motion.clip_id}': joints not in {profile.name} dropped: {jm.dropped}", category=InteropWarning)
    md = dict(motion.metadata, robot=profile.name, joint_names=list(profile.joint_names))
    return motion.replace(
        robot=profile.name, joint_names=list(profile.joint_names), dof_pos_rad=dof, dof_vel_rad_s=vel, metadata=md
    )


# ---------------------------------------------------------------------------- kinematics


def body_names(profile) -> list[str]:
    """Bodies in MuJoCo's depth-first order (body ids 1.., the world body left out)."""
    return list(profile.body_names)


def body_poses(motion: RobotMotion, profile) -> tuple[np.ndarray, np.ndarray]:
    """(T, B, 3) world positions and (T, B, 4) wxyz orientations (body → world) of every body frame but the
    world body, by forward kinematics (:func:`~wmlabel.robots.kinematics.replay`).

    The orientations are MuJoCo's own ``xquat`` of each posed frame, made continuous in time: converting the
    replay's rotation matrices would give the same rotations but may pick the other sign for a whole body."""
    T, B = motion.num_frames, profile.model.nbody - 1
    quat = np.empty((T, B, 4))

    def keep_quat(t: int, data) -> None:
        quat[t] = data.xquat[1:]

    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    rep = replay(profile.model, qpos, each_frame=keep_quat)
    return rep.body_pos_m[:, 1:], rot.quat_continuous(quat)


def angular_velocity_world(quat_wxyz: np.ndarray, fps: float) -> np.ndarray:
    """(T, ..., 3) world-frame angular velocity (rad/s) of (T, ..., 4) orientations.

    Central differences: ω_t = log(q_{t+1} ⊗ q_{t-1}*) / (2 Δt), one-sided at the ends — the
    rotational counterpart of :func:`~wmlabel.motion.finite_difference` used for positions.
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    T = len(q)
    if T < 2:
        return np.zeros(q.shape[:-1] + (3,))
    nxt = np.concatenate([q[1:], q[-1:]])
    prv = np.concatenate([q[:1], q[:-1]])
    steps = np.full((T,) + (1,) * (q.ndim - 1), 2.0)
    steps[0] = steps[-1] = 1.0
    rv = rot.quat_to_rotvec(rot.quat_mul(nxt, rot.quat_conj(prv)))
    return rv * fps / steps


def metadata_json(motion: RobotMotion) -> str:
    return json.dumps(motion.full_metadata(), sort_keys=True)


def parse_metadata(text, path: Path) -> dict | None:
    """Our metadata embedded in a peer file; None when absent, InputError when unreadable."""
    if text is None:
        return None
    try:
        md = json.loads(str(np.asarray(text).reshape(-1)[0]) if not isinstance(text, str) else text)
    except (ValueError, IndexError):
        raise InputError(f"field '{METADATA_FIELD}' is not valid JSON", path) from None
    return md if isinstance(md, dict) else None
