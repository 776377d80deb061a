"""Synthetic ``labels`` clips for tests and benchmarks: a robot that sits down on a chair and stands up.

Not a physics simulation: the joint trajectory is a smooth stand → sit → stand blend, and the labels
are written the way the auto-labeller would write them for it — the weightless interval is the part
of the clip where the pelvis is low enough to rest on the chair (the CoM is then behind the feet),
and inside it the leg joints are weightless (``wm_target`` 0) while the waist and arms stay active.
Each clip gets its own timing, sitting depth and small joint noise, so a network has to read the
interval off the posture, not off the clock.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.dataset import clip_path
from wmlabel.motion import Labels, RobotMotion, save_labels
from wmlabel.scene import preset

#: The sitting pose's offsets from the default standing pose (rad), by joint name.
SIT_OFFSETS_RAD = {
    "left_hip_pitch": -1.25,
    "right_hip_pitch": -1.25,
    "left_knee": 1.05,
    "right_knee": 1.05,
    "left_ankle_pitch": 0.15,
    "right_ankle_pitch": 0.15,
    "waist_pitch": 0.25,
    "left_shoulder_pitch": -0.3,
    "right_shoulder_pitch": -0.3,
}

#: Joints labelled weightless while seated (the paper's "lower-limb joints relax").
SIT_WEIGHTLESS_PREFIXES = ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def sit_phase(num_frames: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """Sitting fraction s(t) in [0, 1] per frame: 0 standing, 1 seated; random timing per clip."""
    t = np.arange(num_frames) / fps
    dur = num_frames / fps
    down_start = rng.uniform(0.10, 0.25) * dur
    down_len = rng.uniform(0.10, 0.18) * dur
    hold = rng.uniform(0.20, 0.35) * dur
    up_len = rng.uniform(0.10, 0.15) * dur
    up_start = down_start + down_len + hold
    return _smoothstep((t - down_start) / down_len) * (1.0 - _smoothstep((t - up_start) / up_len))


def synthetic_sit_labels(
    profile,
    clip_id: str = "sit_000",
    *,
    num_frames: int = 300,
    fps: float = 50.0,
    seed: int = 0,
    interval_threshold: float = 0.7,
    noise_rad: float = 0.005,
) -> Labels:
    """One labelled sit-down-and-stand-up clip for ``profile`` (a RobotProfile).

    The weightless interval is ``s(t) >= interval_threshold`` (the seated part of the motion);
    in it the leg joints have ``wm_target`` 0 and ``joint_active`` False; everywhere else all
    joints are active (``wm_target`` 1).
    """
    rng = np.random.default_rng(seed)
    names = list(profile.joint_names)
    K = len(names)
    s = sit_phase(num_frames, fps, rng)
    depth = rng.uniform(0.8, 1.1)  # chair height variation: deeper or shallower sit
    offsets = np.array([SIT_OFFSETS_RAD.get(n, 0.0) for n in names]) * depth
    dof = profile.default_pose_rad[None, :] + s[:, None] * offsets[None, :]
    dof = dof + rng.normal(0.0, noise_rad, size=dof.shape)
    lim = np.asarray(profile.joint_limits_rad)
    dof = np.clip(dof, lim[:, 0], lim[:, 1])

    h0 = profile.default_root_height_m
    root_pos = np.zeros((num_frames, 3))
    root_pos[:, 0] = -0.15 * s * depth  # pelvis moves back over the chair
    root_pos[:, 2] = h0 - 0.30 * s * depth
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (num_frames, 1))
    motion = RobotMotion(
        clip_id=clip_id,
        fps=fps,
        robot=profile.name,
        joint_names=names,
        root_pos_m=root_pos,
        root_quat_wxyz=root_quat,
        dof_pos_rad=dof,
        metadata={"source": {"file": None, "format": "synthetic", "sha256": None}},
    )

    interval = s >= interval_threshold
    weightless = np.array([n.startswith(SIT_WEIGHTLESS_PREFIXES) for n in names])
    joint_active = np.ones((num_frames, K), dtype=bool)
    joint_active[np.ix_(interval, weightless)] = False
    wm_target = joint_active.astype(np.float32)

    feet = list(profile.foot_bodies)
    foot_xy = np.array([[0.0, 0.1], [0.0, -0.1]])
    contact_bodies, points, normals, point_bodies, supporting, polygons = [], [], [], [], [], []
    for f in range(num_frames):
        bodies = feet + ([profile.root_body] if interval[f] else [])
        pts = [[x, y, 0.0] for x, y in foot_xy] + ([[root_pos[f, 0], 0.0, root_pos[f, 2] - 0.1]] if interval[f] else [])
        contact_bodies.append(bodies)
        points.append(np.asarray(pts, dtype=np.float64))
        normals.append(np.tile([0.0, 0.0, 1.0], (len(pts), 1)))
        point_bodies.append(list(bodies))
        supporting.append([profile.root_body] if interval[f] else feet)
        polygons.append(np.array([[-0.05, -0.13], [0.15, -0.13], [0.15, 0.13], [-0.05, 0.13]]))
    com = root_pos + np.array([0.0, 0.0, 0.05])
    return Labels(
        motion=motion,
        contact_bodies=contact_bodies,
        contact_points_m=points,
        contact_normals=normals,
        contact_point_bodies=point_bodies,
        supporting_bodies=supporting,
        com_pos_m=com,
        support_polygon_xy_m=polygons,
        com_in_support=~interval,
        weightless_interval=interval,
        joint_active=joint_active,
        wm_target=wm_target,
        metadata={
            "scene": preset("chair", seat_height_m=round(0.45 - 0.1 * (depth - 0.8), 3)).to_dict(),
            "params": {"synthetic": True, "interval_threshold": interval_threshold},
        },
    )


def write_synthetic_dataset(
    out_dir: str | Path,
    profile=None,
    *,
    num_clips: int = 8,
    num_frames: int = 300,
    fps: float = 50.0,
    seed: int = 0,
) -> list[Path]:
    """Write ``num_clips`` synthetic sit clips as a ``labels`` dataset directory; returns the files."""
    if profile is None:
        from wmlabel.robots import get_profile

        profile = get_profile("g1_23dof")
    paths = []
    for i in range(num_clips):
        labels = synthetic_sit_labels(profile, f"sit_{i:03d}", num_frames=num_frames, fps=fps, seed=seed * 1000 + i)
        paths.append(save_labels(labels, clip_path(out_dir, labels.motion.clip_id)))
    return paths
