"""Resampling a human clip to another frame rate: positions linearly, rotations by slerp."""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot
from wmlabel.motion import HumanMotion


def resample_times(num_frames: int, fps: float, new_fps: float) -> np.ndarray:
    """Output frame times (s): every 1/new_fps from 0 up to the source's last frame time (no frame skipped)."""
    duration = (num_frames - 1) / fps
    n = int(np.floor(duration * new_fps + 1e-9)) + 1
    return np.arange(n) / new_fps


def resample_human(human, new_fps: float):
    """A copy of ``human`` at ``new_fps`` (unchanged object when the rate already matches)."""
    if new_fps is None or abs(new_fps - human.fps) < 1e-9 * human.fps:
        return human
    t = human.time_s
    nt = resample_times(human.num_frames, human.fps, new_fps)
    P = human.joint_pos_m
    idx = np.clip(np.searchsorted(t, nt, side="right") - 1, 0, len(t) - 1)
    nxt = np.minimum(idx + 1, len(t) - 1)
    span = np.where(nxt > idx, t[nxt] - t[idx], 1.0)
    a = ((nt - t[idx]) / span)[:, None, None]
    pos = P[idx] * (1 - a) + P[nxt] * a
    quat = np.stack([rot.slerp_wxyz(t, human.joint_quat_wxyz[:, j], nt) for j in range(P.shape[1])], axis=1)
    md = dict(human.metadata)
    md["resampled_from_fps"] = float(human.fps)
    return HumanMotion(
        human.clip_id,
        float(new_fps),
        list(human.joint_names),
        list(human.joint_parents),
        pos,
        quat,
        human.subject_height_m,
        md,
    )
