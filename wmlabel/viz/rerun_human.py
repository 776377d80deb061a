"""The human skeleton of a ``human_motion`` clip in a recording: joint points and parent→child bones (world, m)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from wmlabel.viz.rerun_base import FRAME_TIMELINE, TIME_TIMELINE

HUMAN_RGB = (60, 60, 60)
BONE_RGB = (110, 110, 110)


def log_human_motion(
    rec: rr.RecordingStream,
    human,
    *,
    entity: str = "world/human",
    offset_m=(0.0, 0.0, 0.0),
    frame_fps: float | None = None,
) -> None:
    """The human skeleton per frame: joint points and one line per parent→child bone.

    ``frame_fps``: the robot's frame rate when shown beside a robot clip, so human frames land on the
    robot's ``frame`` timeline by time (the two may be sampled differently); default the human's own.
    """
    T, J = human.joint_pos_m.shape[:2]
    pos = human.joint_pos_m + np.asarray(offset_m, dtype=np.float64)
    times = np.arange(T) / human.fps
    frames = np.round(times * (frame_fps or human.fps)).astype(np.int64)
    idx = [rr.TimeColumn(FRAME_TIMELINE, sequence=frames), rr.TimeColumn(TIME_TIMELINE, duration=times)]
    bones = [(p, c) for c, p in enumerate(human.joint_parents) if p >= 0]
    rec.log(
        f"{entity}/joints",
        rr.Points3D.from_fields(radii=[0.025], colors=[HUMAN_RGB], labels=list(human.joint_names), show_labels=False),
        static=True,
    )
    rec.send_columns(
        f"{entity}/joints", indexes=idx, columns=rr.Points3D.columns(positions=pos.reshape(-1, 3)).partition([J] * T)
    )
    if bones:
        parents = np.array([p for p, _ in bones])
        children = np.array([c for _, c in bones])
        segs = np.stack([pos[:, parents], pos[:, children]], axis=2).reshape(-1, 2, 3)
        rec.log(f"{entity}/bones", rr.LineStrips3D.from_fields(radii=[0.012], colors=[BONE_RGB]), static=True)
        rec.send_columns(
            f"{entity}/bones",
            indexes=idx,
            columns=rr.LineStrips3D.columns(strips=list(segs)).partition([len(bones)] * T),
        )
