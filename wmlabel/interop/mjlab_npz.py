"""mjlab / BeyondMimic / holosoma motion ``.npz``: per-frame joint state and every body's world pose and velocity.

Arrays (T frames, D joints, B bodies; float32 unless noted):

=================  ===========  ==========================================================
``fps``            (1,) float64  frames per second (a one-element array, as BeyondMimic writes it)
``joint_pos``      (T, D)        joint angles, rad, in ``joint_names`` order = MuJoCo qpos order
``joint_vel``      (T, D)        joint velocities, rad/s
``body_pos_w``     (T, B, 3)     body frame origins in the world, m, in ``body_names`` order
``body_quat_w``    (T, B, 4)     body orientations, body → world, **wxyz**
``body_lin_vel_w`` (T, B, 3)     velocity of each body frame origin, world axes, m/s
``body_ang_vel_w`` (T, B, 3)     angular velocity, world axes, rad/s
``joint_names``    (D,) str      joint names (no ``_joint`` suffix)
``body_names``     (B,) str      body names in MuJoCo's depth-first order (body ids 1.., world left out)
``weightless_metadata``  () str  our metadata as JSON (provenance, stage history); peers ignore it
=================  ===========  ==========================================================

Velocities are central finite differences of the written poses (one-sided at the ends), so a
tracker that compares them with differences of ``body_pos_w`` finds them consistent. All strings
are plain unicode arrays: ``np.load(path)`` reads the file without ``allow_pickle``.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.errors import InputError
from wmlabel.interop import common as c
from wmlabel.motion import RobotMotion, finite_difference

FORMAT = "mjlab-npz"
EXTENSION = ".npz"
REQUIRED = ("joint_pos", "body_pos_w", "body_quat_w")


def arrays(motion: RobotMotion, profile) -> dict[str, np.ndarray]:
    """The file's arrays for a motion in ``profile``'s layout (see the module doc)."""
    order = c.model_joint_order(profile)
    idx = [list(motion.joint_names).index(n) for n in order]
    pos, quat = c.body_poses(motion, profile)
    f32 = np.float32
    return {
        "fps": np.array([motion.fps], dtype=np.float64),
        "joint_pos": motion.dof_pos_rad[:, idx].astype(f32),
        "joint_vel": motion.dof_vel_rad_s[:, idx].astype(f32),
        "body_pos_w": pos.astype(f32),
        "body_quat_w": quat.astype(f32),
        "body_lin_vel_w": finite_difference(pos, motion.fps).astype(f32),
        "body_ang_vel_w": c.angular_velocity_world(quat, motion.fps).astype(f32),
        "joint_names": np.array(order, dtype=str),
        "body_names": np.array(c.body_names(profile), dtype=str),
        c.METADATA_FIELD: np.array(c.metadata_json(motion), dtype=str),
    }


def write(motion: RobotMotion, profile, path: Path) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays(motion, profile))
    wds.atomic_write_bytes(path, buf.getvalue())
    return path


def read(path: Path, profile, fps: float | None = None) -> c.PeerMotion:
    """Parse and check an mjlab-style npz; the root pose is the profile's root body (else body 0)."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"not a readable .npz file ({type(exc).__name__})", path) from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError("is a single .npy array, not an .npz archive of motion fields", path)
    with data:
        try:
            fields = {k: data[k] for k in data.files}
        except ValueError:
            raise InputError("holds pickled objects; only plain arrays are read (np.load without allow_pickle)", path) from None
    missing = [k for k in REQUIRED if k not in fields]
    if missing:
        raise InputError(f"lacks the field(s) {missing} of an mjlab motion npz", path)
    if "fps" in fields:
        rate = c.check_fps(fields["fps"], path)
    elif fps is not None:
        rate = c.check_fps(fps, path, "--fps")
    else:
        raise InputError("has no field 'fps'; give the frame rate (--fps)", path)
    joint_pos = c.as_float_array(fields["joint_pos"], "joint_pos", path, 2)
    joint_vel = c.as_float_array(fields["joint_vel"], "joint_vel", path, 2) if "joint_vel" in fields else None
    body_pos = c.as_float_array(fields["body_pos_w"], "body_pos_w", path, 3, 3)
    body_quat = c.as_float_array(fields["body_quat_w"], "body_quat_w", path, 3, 4)
    for k in ("body_lin_vel_w", "body_ang_vel_w"):
        if k in fields:
            c.as_float_array(fields[k], k, path, 3, 3)  # checked, not needed: recomputed on export
    c.check_frames(path, joint_pos=joint_pos, joint_vel=joint_vel, body_pos_w=body_pos, body_quat_w=body_quat)
    if joint_vel is not None and joint_vel.shape != joint_pos.shape:
        raise InputError(f"field 'joint_vel' has shape {joint_vel.shape}, joint_pos {joint_pos.shape}", path)
    if body_pos.shape[1] != body_quat.shape[1]:
        raise InputError(f"body_pos_w has {body_pos.shape[1]} bodies, body_quat_w {body_quat.shape[1]}", path)
    body_quat = c.unit_quaternions(body_quat, "body_quat_w", path)

    joint_names = None
    for key in ("joint_names", "dof_names"):
        if key in fields:
            joint_names = c.names_list(fields[key], key, path)
            if len(joint_names) != joint_pos.shape[1]:
                raise InputError(f"joint count mismatch: joint_pos has {joint_pos.shape[1]} columns, field '{key}' {len(joint_names)} names", path)
            break
    root = 0
    notes = []
    if "body_names" in fields:
        bodies = c.names_list(fields["body_names"], "body_names", path)
        if len(bodies) != body_pos.shape[1]:
            raise InputError(f"field 'body_names' has {len(bodies)} names for {body_pos.shape[1]} bodies", path)
        if profile.root_body not in bodies:
            raise InputError(f"field 'body_names' has no root body '{profile.root_body}'", path)
        root = bodies.index(profile.root_body)
    else:
        notes.append(f"no body_names: root pose taken from body 0 (MuJoCo order puts '{profile.root_body}' first)")
    return c.PeerMotion(
        fps=rate,
        joint_names=joint_names,
        root_pos_m=body_pos[:, root],
        root_quat_wxyz=body_quat[:, root],
        dof_pos_rad=joint_pos,
        dof_vel_rad_s=joint_vel,
        metadata=c.parse_metadata(fields.get(c.METADATA_FIELD), path),
        notes=notes,
    )
