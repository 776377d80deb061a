"""mjlab / BeyondMimic motion ``.npz``: per-frame joint state and every body's world pose and velocity.

Reading also takes the holosoma / IsaacLab-style layout, where ``joint_pos`` is MuJoCo's qpos
(root xyz, root quaternion wxyz, then the joints) and ``joint_vel`` its qvel (6 root velocities,
then the joints); :func:`joint_layout` tells the two apart from the widths and ``joint_names``.
Writing that layout is :mod:`wmlabel.interop.holosoma_npz`.

Arrays (T frames, D joints, B bodies; float32 unless noted):

=================  ===========  ==========================================================
``fps``            (1,) float64  frames per second (a one-element array, as BeyondMimic writes it)
``joint_pos``      (T, D)        joint angles, rad, in ``joint_names`` order = MuJoCo qpos order
``joint_vel``      (T, D)        joint velocities, rad/s
``body_pos_w``     (T, B, 3)     body frame origins in the world, m, in ``body_names`` order
``body_quat_w``    (T, B, 4)     body orientations, body → world, **wxyz**
``body_lin_vel_w`` (T, B, 3)     velocity of each body frame origin, world axes, m/s
``body_ang_vel_w`` (T, B, 3)     angular velocity, world axes, rad/s
``joint_names``    (D,) str      the MJCF's joint names (``left_hip_pitch_joint``; read with or without the suffix)
``body_names``     (B,) str      body names in MuJoCo's depth-first order (body ids 1.., world left out)
``weightless_metadata``  () str  our metadata as JSON (provenance, stage history); peers ignore it
=================  ===========  ==========================================================

Velocities are central finite differences of the written poses (one-sided at the ends), so a
tracker that compares them with differences of ``body_pos_w`` finds them consistent. All strings
are plain unicode arrays: ``np.load(path)`` reads the file without ``allow_pickle``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.errors import InputError
from wmlabel.interop import common as c
from wmlabel.motion import RobotMotion, finite_difference
from wmlabel.safe_load import load_npz

FORMAT = "mjlab-npz"
EXTENSION = ".npz"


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
        "joint_names": np.array(c.mjcf_names(order), dtype=str),
        "body_names": np.array(c.body_names(profile), dtype=str),
        c.METADATA_FIELD: np.array(c.metadata_json(motion), dtype=str),
    }


def write(motion: RobotMotion, profile, path: Path) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays(motion, profile))
    wds.atomic_write_bytes(path, buf.getvalue())
    return path


ROOT_QPOS = 7  # root position xyz + root quaternion wxyz in front of the joints (MuJoCo free joint qpos)
ROOT_QVEL = 6  # root linear velocity (world axes) + angular velocity (root body axes) (free joint qvel)


def joint_layout(width: int, vel_width: int | None, names: list[str] | None, profile, path: Path) -> str:
    """``"joints"`` when ``joint_pos`` holds the joints only (mjlab, BeyondMimic), ``"qpos"`` when it
    is MuJoCo's qpos, root first (holosoma, IsaacLab-style exporters); told apart by the widths of
    ``joint_pos`` / ``joint_vel`` against the joint names (or, without names, the profile's layouts)."""
    if names is not None:
        counts = [len(names)]
        what = f"{len(names)} joint_names"
    else:
        counts = sorted({len(c.mjcf_joint_order(profile)), profile.num_dof})
        what = f"no joint_names ({profile.name}: {' or '.join(map(str, counts))} joints)"
    for layout, pos_extra, vel_extra in (("joints", 0, 0), ("qpos", ROOT_QPOS, ROOT_QVEL)):
        for n in counts:
            if width == n + pos_extra and (vel_width is None or vel_width == n + vel_extra):
                return layout
    vel = "" if vel_width is None else f" (joint_vel {vel_width})"
    alt = " or ".join(f"{n} with joint_vel {n}" for n in counts)
    alt_q = " or ".join(f"{n + ROOT_QPOS} with joint_vel {n + ROOT_QVEL}" for n in counts)
    raise InputError(
        f"joint count mismatch: joint_pos has {width} columns{vel} for {what}; expected joint_pos {alt} (joints only, "
        f"as mjlab writes) or {alt_q} (MuJoCo qpos / qvel: root xyz + quaternion wxyz / 6 root velocities, then the "
        "joints, as holosoma writes)",
        path,
    )


def _load(path: Path) -> dict[str, np.ndarray]:
    fields, _ = load_npz(path)  # no pickle: an object field refuses the file
    return fields


def _names(fields: dict, key_options: tuple[str, ...], path: Path) -> tuple[str | None, list[str] | None]:
    for key in key_options:
        if key in fields:
            return key, c.names_list(fields[key], key, path)
    return None, None


def read(path: Path, profile, fps: float | None = None) -> c.PeerMotion:
    """Parse and check an mjlab- or holosoma-style npz (layout from the widths, see :func:`joint_layout`).

    Joints-only files take the root pose from the profile's root body in ``body_pos_w`` /
    ``body_quat_w`` (body 0 without ``body_names``); qpos files from ``joint_pos[:, :7]``."""
    fields = _load(path)
    if "joint_pos" not in fields:
        raise InputError("lacks the field 'joint_pos' of an mjlab / holosoma motion npz", path)
    if "fps" in fields:
        rate = c.check_fps(fields["fps"], path)
    elif fps is not None:
        rate = c.check_fps(fps, path, "--fps")
    else:
        raise InputError("has no field 'fps'; give the frame rate (--fps)", path)
    joint_pos = c.as_float_array(fields["joint_pos"], "joint_pos", path, 2)
    joint_vel = c.as_float_array(fields["joint_vel"], "joint_vel", path, 2) if "joint_vel" in fields else None
    key, joint_names = _names(fields, ("joint_names", "dof_names"), path)
    layout = joint_layout(
        joint_pos.shape[1], None if joint_vel is None else joint_vel.shape[1], joint_names, profile, path
    )
    if layout == "joints":
        missing = [k for k in ("body_pos_w", "body_quat_w") if k not in fields]
        if missing:
            raise InputError(
                f"lacks the field(s) {missing}: a joints-only joint_pos needs the root pose from the bodies", path
            )
    bodies = _bodies(fields, profile, path)
    c.check_frames(path, joint_pos=joint_pos, joint_vel=joint_vel, **{k: v for k, v in bodies.items() if k != "root"})
    notes = []
    if layout == "qpos":
        root_pos = joint_pos[:, :3]
        root_quat = c.unit_quaternions(joint_pos[:, 3:ROOT_QPOS], "joint_pos[:, 3:7] (root quaternion wxyz)", path)
        dof_pos, dof_vel = joint_pos[:, ROOT_QPOS:], None if joint_vel is None else joint_vel[:, ROOT_QVEL:]
        notes.append("joint_pos read as MuJoCo qpos (root xyz, quaternion wxyz, joints), joint_vel as qvel")
    else:
        root = bodies["root"]
        if root is None:
            root = 0
            notes.append(f"no body_names: root pose taken from body 0 (MuJoCo order puts '{profile.root_body}' first)")
        root_pos, root_quat = bodies["body_pos_w"][:, root], bodies["body_quat_w"][:, root]
        dof_pos, dof_vel = joint_pos, joint_vel
    return c.PeerMotion(
        fps=rate,
        joint_names=joint_names,
        root_pos_m=root_pos,
        root_quat_wxyz=root_quat,
        dof_pos_rad=dof_pos,
        dof_vel_rad_s=dof_vel,
        metadata=c.parse_metadata(fields.get(c.METADATA_FIELD), path),
        notes=notes,
    )


def _bodies(fields: dict, profile, path: Path) -> dict:
    """The checked body arrays present (``body_pos_w`` …) and ``root``: the index of the profile's
    root body in ``body_names`` (None when the file has no names)."""
    out: dict = {}
    for k, width in (("body_pos_w", 3), ("body_quat_w", 4), ("body_lin_vel_w", 3), ("body_ang_vel_w", 3)):
        if k in fields:
            out[k] = c.as_float_array(fields[k], k, path, 3, width)
    counts = {k: v.shape[1] for k, v in out.items()}
    if len(set(counts.values())) > 1:
        raise InputError(f"body fields disagree on the number of bodies: {counts}", path)
    if "body_quat_w" in out:
        out["body_quat_w"] = c.unit_quaternions(out["body_quat_w"], "body_quat_w", path)
    out["root"] = None
    if "body_names" in fields:
        names = c.names_list(fields["body_names"], "body_names", path)
        if counts and len(names) != next(iter(counts.values())):
            raise InputError(
                f"field 'body_names' has {len(names)} names for {next(iter(counts.values()))} bodies", path
            )
        if profile.root_body in names:
            out["root"] = names.index(profile.root_body)
        elif "body_pos_w" in out:
            raise InputError(f"field 'body_names' has no root body '{profile.root_body}'", path)
    return out
