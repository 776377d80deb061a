"""holosoma (and IsaacLab-style) whole-body-tracking motion ``.npz``: the mjlab arrays, but with
``joint_pos`` / ``joint_vel`` holding MuJoCo's qpos / qvel, root first.

holosoma's motion loader (``holosoma/managers/command/terms/wbt.py``, ``MotionLoader``) reads
``fps``, ``joint_pos[:, 7:]``, ``joint_vel[:, 6:]``, ``body_pos_w``, ``body_quat_w`` (wxyz),
``body_lin_vel_w``, ``body_ang_vel_w``, ``joint_names`` and ``body_names``; it asserts
``len(joint_names) == joint_pos.shape[1] - 7`` and ``len(body_names) == body_pos_w.shape[1]``, and
looks every robot joint and body up by exact name (joints with the ``_joint`` suffix).

Arrays (T frames, J = every 1-DOF joint of the profile's MJCF, B bodies; float32 unless noted):

=================  =============  ========================================================================
``fps``            (1,) float64   frames per second
``joint_pos``      (T, 7 + J)     qpos: root position (world, m), root quaternion (root → world, wxyz),
                                  then joint angles (rad) in ``joint_names`` order
``joint_vel``      (T, 6 + J)     qvel: root linear velocity (world axes, m/s), root angular velocity
                                  (root body axes, rad/s, MuJoCo's free-joint convention), joint rad/s
``body_*``                        as in :mod:`wmlabel.interop.mjlab_npz`
``joint_names``    (J,) str       joint names **with** the ``_joint`` suffix, as holosoma's robot config
``body_names``     (B,) str       body names, MuJoCo depth-first order
=================  =============  ========================================================================

Joints the profile locks (the G1's wrists in ``g1_23dof``) are written at their locked angle,
0 rad, so a 23-joint clip still fills holosoma's 29-joint G1. Reading is
:func:`wmlabel.interop.mjlab_npz.read`, which detects this layout from the widths.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.interop import common as c
from wmlabel.interop import mjlab_npz
from wmlabel.motion import RobotMotion, finite_difference

FORMAT = "holosoma-npz"
EXTENSION = ".npz"


def arrays(motion: RobotMotion, profile) -> dict[str, np.ndarray]:
    """The file's arrays for a motion in ``profile``'s layout (see the module doc)."""
    out = mjlab_npz.arrays(motion, profile)
    names = list(c.mjcf_joint_order(profile))
    T = motion.num_frames
    q, dq = np.zeros((T, len(names))), np.zeros((T, len(names)))  # locked joints: 0 rad, standing still
    col = {n: k for k, n in enumerate(motion.joint_names)}
    for j, name in enumerate(names):
        if name in col:
            q[:, j] = motion.dof_pos_rad[:, col[name]]
            dq[:, j] = motion.dof_vel_rad_s[:, col[name]]
    # free-joint qvel: d/dt of the root position in world axes, the angular velocity in the root's axes
    lin = finite_difference(motion.root_pos_m, motion.fps)
    ang_root = rot.quat_rotate(
        rot.quat_conj(motion.root_quat_wxyz), c.angular_velocity_world(motion.root_quat_wxyz, motion.fps)
    )
    f32 = np.float32
    out["joint_pos"] = np.concatenate([motion.root_pos_m, motion.root_quat_wxyz, q], axis=1).astype(f32)
    out["joint_vel"] = np.concatenate([lin, ang_root, dq], axis=1).astype(f32)
    out["joint_names"] = np.array(c.mjcf_names(names), dtype=str)
    return out


def write(motion: RobotMotion, profile, path: Path) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays(motion, profile))
    wds.atomic_write_bytes(path, buf.getvalue())
    return path


def read(path: Path, profile, fps: float | None = None) -> c.PeerMotion:
    return mjlab_npz.read(path, profile, fps=fps)
