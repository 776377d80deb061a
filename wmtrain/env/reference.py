"""The reference motion the policy tracks, resampled to the control rate, with body positions by FK.

Built from a ``labels`` file (the training input): joint angles and velocities, root pose, and the
scene stored in ``metadata["scene"]``. Everything is in the world frame (Z-up, metres, radians, wxyz).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.motion import Labels, RobotMotion, check_robot, load_labels
from wmlabel.scene import Scene


@dataclass
class Reference:
    """A clip at the control rate: T control steps of period ``dt_s``."""

    clip_id: str
    dt_s: float
    joint_names: list[str]
    dof_pos_rad: np.ndarray  # (T, K)
    dof_vel_rad_s: np.ndarray  # (T, K)
    root_pos_m: np.ndarray  # (T, 3) world
    root_quat_wxyz: np.ndarray  # (T, 4) root -> world
    root_lin_vel_m_s: np.ndarray  # (T, 3) world
    root_ang_vel_rad_s: np.ndarray  # (T, 3) world
    body_names: list[str]  # keypoint bodies (every robot body)
    body_pos_m: np.ndarray  # (T, B, 3) world, by forward kinematics
    scene: Scene | None

    @property
    def num_steps(self) -> int:
        return len(self.dof_pos_rad)

    @property
    def duration_s(self) -> float:
        return (self.num_steps - 1) * self.dt_s


def _interp(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    flat = values.reshape(len(values), -1)
    out = np.stack([np.interp(new_times, times, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(new_times),) + values.shape[1:])


def angular_velocity_world(quat_wxyz: np.ndarray, dt_s: float) -> np.ndarray:
    """(T, 3) world-frame angular velocity from a (T, 4) track: ω_t = rotvec(q_{t+1} q_t^{-1}) / dt (last repeats)."""
    if len(quat_wxyz) < 2:
        return np.zeros((len(quat_wxyz), 3))
    dq = rot.quat_mul(quat_wxyz[1:], rot.quat_conj(quat_wxyz[:-1]))
    w = rot.quat_to_rotvec(dq) / dt_s
    return np.concatenate([w, w[-1:]], axis=0)


def reference_from_motion(motion: RobotMotion, profile, dt_s: float, scene: Scene | None = None) -> Reference:
    """Resample ``motion`` to period ``dt_s`` and compute every body's world position by FK."""
    if motion.num_frames < 2:
        raise InputError(f"clip '{motion.clip_id}' has {motion.num_frames} frame(s); tracking needs at least 2")
    t_src = motion.time_s
    n = int(np.floor(t_src[-1] / dt_s + 1e-9)) + 1
    t = np.arange(n) * dt_s
    dof = _interp(t_src, motion.dof_pos_rad, t)
    dof_vel = _interp(t_src, motion.dof_vel_rad_s, t)
    root = _interp(t_src, motion.root_pos_m, t)
    quat = rot.slerp_wxyz(t_src, rot.quat_normalize(motion.root_quat_wxyz), t)
    lin_vel = np.gradient(root, dt_s, axis=0) if n > 1 else np.zeros_like(root)
    ang_vel = angular_velocity_world(quat, dt_s)

    model = profile.model
    data = mujoco.MjData(model)
    names = [model.body(i).name for i in range(1, model.nbody)]
    body_pos = np.empty((n, len(names), 3))
    qpos = profile.qpos_from(root, quat, dof)
    for k in range(n):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        body_pos[k] = data.xpos[1:]
    return Reference(
        motion.clip_id,
        dt_s,
        list(motion.joint_names),
        dof,
        dof_vel,
        root,
        quat,
        lin_vel,
        ang_vel,
        names,
        body_pos,
        scene,
    )


def reference_from_labels(labels: Labels, profile, dt_s: float) -> Reference:
    """The reference of a labels object; its scene comes from ``labels.metadata["scene"]`` (None = flat ground)."""
    check_robot(labels.motion.full_metadata(), profile)
    scene_dict = labels.metadata.get("scene")
    scene = Scene.from_dict(scene_dict) if scene_dict else None
    return reference_from_motion(labels.motion, profile, dt_s, scene)


def find_labels_file(labels_dir: str | Path, clip_id: str) -> Path:
    """The labels file of ``clip_id`` in a dataset directory (by file name first, then by metadata)."""
    from wmlabel import dataset as wds

    labels_dir = Path(labels_dir)
    if labels_dir.is_file():
        return labels_dir
    if not labels_dir.is_dir():
        raise InputError("labels directory not found", labels_dir)
    direct = wds.clip_path(labels_dir, clip_id)
    if direct.is_file():
        return direct
    for f in wds.iter_parquet_files([labels_dir]):
        try:
            md = wds.read_metadata(f)
        except Exception:  # a broken file in the directory is not ours to report here
            md = None
        if md is not None and md.get("clip_id") == clip_id:
            return f
    raise InputError(f"no labels file for clip '{clip_id}'", labels_dir)


def load_reference(labels_dir: str | Path, clip_id: str, profile, dt_s: float) -> Reference:
    path = find_labels_file(labels_dir, clip_id)
    labels = load_labels(path)
    if labels.motion.clip_id != clip_id:
        raise InputError(f"holds clip '{labels.motion.clip_id}', not '{clip_id}'", path)
    check_robot(labels.motion.full_metadata(), profile, path)
    return reference_from_labels(labels, profile, dt_s)
