"""Rerun recordings of any stage's output: the robot as its collision capsules, the scene, the labels.

This module records whole clips (:func:`log_clip`, :func:`write_rrd`, :func:`record_file`, :func:`spawn_viewer`)
and lays out the viewer (:func:`blueprint`); the entities are logged by :mod:`wmlabel.viz.rerun_scene`,
:mod:`~wmlabel.viz.rerun_robot`, :mod:`~wmlabel.viz.rerun_labels` and :mod:`~wmlabel.viz.rerun_human` on the
timelines and colours of :mod:`~wmlabel.viz.rerun_base`, and their public names are importable from here.

Entity layout (world frame Z-up, metres; every temporal entity is on two timelines: ``frame``, a
sequence, and ``time``, a duration in seconds):

- ``world/robot/capsules``, ``world/robot/spheres``: the collision geoms, coloured per body by label
  state (active blue, weightless red, grey without labels; red→blue by predicted level when only a
  prediction is given);
- ``world/ground``, ``world/scene/<box>``: the scene;
- ``world/contacts/points``, ``world/contacts/normals``: contacts (labels files);
- ``world/com``, ``world/com/projection``, ``world/com/drop``: the CoM, P(t) on the ground and the
  line between them; ``world/support_polygon``: S(t);
- ``world/human/joints``, ``world/human/bones``: the human skeleton (human_motion input or --compare);
- ``states/weightless_interval``, ``states/com_in_support``, ``states/joints/<joint>``,
  ``states/contacts/<body>``: lanes of the state timeline view (the interval as a highlighted span);
- ``timeseries/wm_target/<joint>``, ``timeseries/wm_pred/<joint>``, ``timeseries/dof_pos_rad/<joint>``,
  ``timeseries/keypoint_error_m/<series>``, ``timeseries/com_height_m``;
- ``timeseries/retarget_jitter/max_second_difference_rad`` (per frame, the largest |q[t+1] − 2q[t] +
  q[t−1]| over the joints) with the flip threshold, and the lane ``quality/flips`` marking the frames
  above it (where the output shakes).

Bulk data goes through ``send_columns`` (one call per entity) so a long clip records in a second.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wmlabel.viz import default_file_mode
from wmlabel.viz.rerun_base import APPLICATION_ID, FRAME_TIMELINE, GROUND_Z_M, TIME_TIMELINE, joint_palette
from wmlabel.viz.rerun_human import log_human_motion
from wmlabel.viz.rerun_labels import NORMAL_LENGTH_M, log_labels
from wmlabel.viz.rerun_robot import log_robot_motion
from wmlabel.viz.rerun_scene import log_scene, log_world

COMPARE_OFFSET_M = (0.0, 1.0, 0.0)  # human beside the robot, on its left (+y)


def new_recording(clip_id: str, *, recording_id: str | None = None) -> rr.RecordingStream:
    """A fresh recording stream for a clip (not the global one: several may coexist).

    The id is random unless given: a viewer merges recordings that share an id, and two views of the
    same clip (say before and after re-annotating) must not mix. The clip id goes into the
    recording's name (see :func:`log_clip`)."""
    return rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)


# ---------------------------------------------------------------------------- layout


def blueprint(inputs) -> rrb.Blueprint:
    """The default layout: 3D view left; state lanes and the time series right."""
    right: list = []
    if inputs.labels is not None:
        right.append(rrb.StateTimelineView(origin="states", name="weightless states"))
        wm_contents = ["timeseries/wm_target/**", "timeseries/weightless_interval"]
        if inputs.prediction is not None:
            wm_contents.append("timeseries/wm_pred/**")
        right.append(
            rrb.TimeSeriesView(
                origin="timeseries",
                contents=wm_contents,
                name="wm_target" + (" vs wm_pred" if inputs.prediction is not None else ""),
            )
        )
    elif inputs.prediction is not None:
        right.append(rrb.TimeSeriesView(origin="timeseries/wm_pred", name="wm_pred"))
    if inputs.motion is not None:
        right.append(rrb.TimeSeriesView(origin="timeseries/dof_pos_rad", name="joint angles (rad)"))
        heights = ["timeseries/com_height_m", "timeseries/root_height_m"]
        right.append(rrb.TimeSeriesView(origin="timeseries", contents=heights, name="heights (m)"))
        if inputs.keypoint_errors_m:
            right.append(rrb.TimeSeriesView(origin="timeseries/keypoint_error_m", name="retarget keypoint error (m)"))
        right.append(rrb.TimeSeriesView(origin="timeseries/retarget_jitter", name="jitter (rad/frame²)"))
        right.append(rrb.StateTimelineView(origin="quality", name="flips"))
    main = rrb.Spatial3DView(origin="world", name=f"{inputs.clip_id} ({inputs.kind})")
    if not right:
        return rrb.Blueprint(main, collapse_panels=False)
    return rrb.Blueprint(rrb.Horizontal(main, rrb.Vertical(*right), column_shares=[3, 2]), collapse_panels=False)


# ---------------------------------------------------------------------------- whole clips


def log_clip(rec: rr.RecordingStream, inputs, profile=None) -> None:
    """Log everything loaded for a clip (:class:`wmlabel.viz.inputs.ClipInputs`) into ``rec``."""
    log_world(rec)
    rec.send_recording_name(f"{inputs.clip_id} · {inputs.kind}")
    if inputs.motion is not None:
        from wmlabel.motion import check_robot
        from wmlabel.robots import get_profile

        motion = inputs.motion
        profile = profile or get_profile(motion.robot)
        check_robot({"robot": motion.robot, "joint_names": motion.joint_names}, profile, inputs.path)
        center = motion.root_pos_m[:, :2].mean(axis=0) if motion.num_frames else np.zeros(2)
        robot_scene = inputs.scene if inputs.scene is not None and inputs.scene.frame == "robot" else None
        log_scene(rec, robot_scene, center_xy_m=center, extent_m=_extent(motion.root_pos_m, inputs.human is not None))
        log_robot_motion(
            rec, motion, profile, inputs.labels, inputs.prediction, keypoint_errors_m=inputs.keypoint_errors_m
        )
        if inputs.human is not None:
            log_human_motion(rec, inputs.human, offset_m=COMPARE_OFFSET_M, frame_fps=motion.fps)
    elif inputs.human is not None:
        human = inputs.human
        center = human.joint_pos_m[:, 0, :2].mean(axis=0) if human.num_frames else np.zeros(2)
        log_scene(rec, inputs.scene, center_xy_m=center, extent_m=_extent(human.joint_pos_m[:, 0], False))
        log_human_motion(rec, human)
    rec.send_blueprint(blueprint(inputs))


def _extent(root_pos_m: np.ndarray, wide: bool) -> float:
    span = float(np.ptp(root_pos_m[:, :2], axis=0).max()) if len(root_pos_m) else 0.0
    return max(3.0, span + 2.0) + (2.0 if wide else 0.0)


def write_rrd(inputs, out_rrd, profile=None) -> Path:
    """Write the recording of loaded clip ``inputs`` to ``out_rrd``, whole or not at all (written
    beside the target, then renamed)."""
    out = Path(out_rrd)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        rec = new_recording(inputs.clip_id)
        rec.save(tmp)
        with rec:  # leaving the block flushes and finalises the file sink (footer written)
            log_clip(rec, inputs, profile)
        del rec
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600 files; give the usual umask mode
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def record_file(path, out_rrd, clip: str | None = None, compare=False, prediction=None, profile=None) -> Path:
    """Write a ``.rrd`` recording of one clip of ``path`` (a file or dataset directory); returns its path.

    ``compare``: a human_motion file/directory to show beside the robot, or True to look for one.
    ``prediction``: a file with a ``wm_pred`` column for this clip.
    """
    from wmlabel.viz.inputs import load_clip

    return write_rrd(load_clip(path, clip=clip, compare=compare or None, prediction=prediction), out_rrd, profile)


def spawn_viewer(inputs, profile=None) -> None:
    """Open a viewer (needs a display) and stream the loaded clip to it."""
    rec = new_recording(inputs.clip_id)
    rec.spawn()
    with rec:
        log_clip(rec, inputs, profile)


__all__ = [
    "APPLICATION_ID",
    "COMPARE_OFFSET_M",
    "FRAME_TIMELINE",
    "GROUND_Z_M",
    "NORMAL_LENGTH_M",
    "TIME_TIMELINE",
    "blueprint",
    "joint_palette",
    "log_clip",
    "log_human_motion",
    "log_labels",
    "log_robot_motion",
    "log_scene",
    "log_world",
    "new_recording",
    "record_file",
    "spawn_viewer",
    "write_rrd",
]
