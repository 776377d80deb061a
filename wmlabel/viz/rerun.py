"""Rerun recordings of any stage's output: the robot as its collision capsules, the scene, the labels.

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

import colorsys
import os
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wmlabel.rotations import wxyz_to_xyzw
from wmlabel.viz import default_file_mode
from wmlabel.viz.poses import (
    STATE_COLORS_RGB,
    STATE_WEIGHTLESS,
    blend_colors,
    body_states,
    intervals,
    joint_states,
    robot_poses,
)

APPLICATION_ID = "wmlabel"
FRAME_TIMELINE = "frame"
TIME_TIMELINE = "time"
COMPARE_OFFSET_M = (0.0, 1.0, 0.0)  # human beside the robot, on its left (+y)
NORMAL_LENGTH_M = 0.12  # drawn length of a contact normal
GROUND_Z_M = 0.002  # P(t) and S(t) drawn just above the ground so they are not hidden by it

_RED = (220, 45, 40)
_BLUE = (40, 110, 220)
_GREEN = (40, 170, 80)
_ORANGE = (240, 140, 20)
_GROUND_RGBA = (205, 205, 200, 255)
_SCENE_RGBA = (190, 150, 100, 255)
_HUMAN_RGB = (60, 60, 60)


def _rgba(rgb, a: int = 255) -> int:
    r, g, b = (int(v) for v in rgb)
    return (r << 24) | (g << 16) | (b << 8) | a


def _entity(*parts: str) -> str:
    return "/".join(rr.escape_entity_path_part(p) if i else p for i, p in enumerate(parts))


def _indexes(frames: np.ndarray, fps: float) -> list[rr.TimeColumn]:
    frames = np.asarray(frames, dtype=np.int64)
    return [rr.TimeColumn(FRAME_TIMELINE, sequence=frames), rr.TimeColumn(TIME_TIMELINE, duration=frames / float(fps))]


def joint_palette(joint_names) -> np.ndarray:
    """(K, 3) distinct RGB per joint, hue by position in the joint order (limbs get neighbouring hues)."""
    K = max(len(joint_names), 1)
    return np.array([[round(255 * c) for c in colorsys.hsv_to_rgb(i / K, 0.75, 0.85)] for i in range(len(joint_names))], dtype=np.uint8).reshape(-1, 3)


# ---------------------------------------------------------------------------- recording


def new_recording(clip_id: str, *, recording_id: str | None = None) -> rr.RecordingStream:
    """A fresh recording stream for a clip (not the global one: several may coexist).

    The id is random unless given: a viewer merges recordings that share an id, and two views of the
    same clip (say before and after re-annotating) must not mix. The clip id goes into the
    recording's name (see :func:`log_clip`)."""
    return rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)


def log_world(rec: rr.RecordingStream) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def log_scene(rec: rr.RecordingStream, scene, *, extent_m: float = 3.0, center_xy_m=(0.0, 0.0), offset_m=(0.0, 0.0, 0.0), entity: str = "world") -> None:
    """Static scene: the ground (a thin slab under z = 0 of ``extent_m`` side) and the scene's boxes.

    ``scene`` is a :class:`wmlabel.scene.Scene`, its dict, or None (ground only).
    """
    from wmlabel.scene import Scene

    if isinstance(scene, dict):
        scene = Scene.from_dict(scene)
    off = np.asarray(offset_m, dtype=np.float64)
    if scene is None or scene.ground:
        rec.log(
            f"{entity}/ground",
            rr.Boxes3D(centers=[[center_xy_m[0] + off[0], center_xy_m[1] + off[1], -0.005 + off[2]]], half_sizes=[[extent_m / 2, extent_m / 2, 0.005]], colors=[_GROUND_RGBA], fill_mode="solid", labels=["ground"], show_labels=False),
            static=True,
        )
    if scene is None:
        return
    for b in scene.boxes:
        rec.log(
            _entity(f"{entity}/scene", b.name),
            rr.Boxes3D(
                centers=[np.asarray(b.center_m) + off],
                half_sizes=[b.half_size_m],
                quaternions=[rr.Quaternion(xyzw=wxyz_to_xyzw(np.asarray(b.quat_wxyz)))],
                colors=[_SCENE_RGBA],
                fill_mode="solid",
                labels=[f"{b.name} ({b.kind})"],
                show_labels=False,
            ),
            static=True,
        )


def _geom_colors(states: np.ndarray, body_ids: np.ndarray, levels: np.ndarray | None) -> np.ndarray:
    """(T*G, 3) RGB of each geom from the state code of its body (or a per-body predicted level)."""
    if levels is not None:
        return blend_colors(levels[:, body_ids]).reshape(-1, 3)
    return STATE_COLORS_RGB[states[:, body_ids]].reshape(-1, 3)


def log_robot_motion(
    rec: rr.RecordingStream,
    motion,
    profile,
    labels=None,
    prediction: np.ndarray | None = None,
    *,
    entity: str = "world/robot",
    keypoint_errors_m: dict[str, np.ndarray] | None = None,
    time_series: bool = True,
) -> None:
    """The robot's collision geoms per frame (MuJoCo forward kinematics), its CoM, joint angles.

    Bodies are coloured by ``labels.wm_target`` (blue active, red weightless, grey without labels);
    with no labels but a ``prediction`` (T, K) of relaxation levels, by the predicted level of the
    joint that moves each body (red 0 → blue 1). With labels, also logs :func:`log_labels`.
    """
    T, fps = motion.num_frames, motion.fps
    idx = _indexes(np.arange(T), fps)
    poses = robot_poses(profile, motion)
    wm = labels.wm_target if labels is not None else None
    states = body_states(profile, wm, T)
    levels = None
    if labels is None and prediction is not None:
        from wmlabel.viz.poses import body_joint_index

        bj = body_joint_index(profile)
        levels = np.ones((T, len(bj)))
        levels[:, 1:] = np.asarray(prediction)[:, bj[1:]]
    body_names = poses.body_names

    caps = poses.capsules
    if caps.names:
        G = len(caps.names)
        rec.log(
            f"{entity}/capsules",
            rr.Capsules3D.from_fields(
                lengths=2.0 * caps.half_length_m,
                radii=caps.radius_m,
                labels=[body_names[b] for b in caps.body_ids],
                show_labels=False,
                fill_mode="solid",
            ),
            static=True,
        )
        rec.send_columns(
            f"{entity}/capsules",
            indexes=idx,
            columns=rr.Capsules3D.columns(
                translations=caps.capsule_start_m().reshape(-1, 3),
                quaternions=wxyz_to_xyzw(caps.quat_wxyz.reshape(-1, 4)),
                colors=_geom_colors(states, caps.body_ids, levels),
            ).partition([G] * T),
        )
    sph = poses.spheres
    if sph.names:
        G = len(sph.names)
        rec.log(
            f"{entity}/spheres",
            rr.Ellipsoids3D.from_fields(half_sizes=np.repeat(sph.radius_m[:, None], 3, axis=1), labels=[body_names[b] for b in sph.body_ids], show_labels=False, fill_mode="solid"),
            static=True,
        )
        rec.send_columns(
            f"{entity}/spheres",
            indexes=idx,
            columns=rr.Ellipsoids3D.columns(centers=sph.pos_m.reshape(-1, 3), colors=_geom_colors(states, sph.body_ids, levels)).partition([G] * T),
        )

    com = labels.com_pos_m if labels is not None else poses.com_pos_m
    _log_com(rec, com, labels, fps)
    if time_series:
        for k, name in enumerate(motion.joint_names):
            _series(rec, _entity("timeseries/dof_pos_rad", name), motion.dof_pos_rad[:, k], idx, name, joint_palette(motion.joint_names)[k])
        _series(rec, "timeseries/com_height_m", com[:, 2], idx, "CoM height (m)", (90, 90, 90))
        _series(rec, "timeseries/root_height_m", motion.root_pos_m[:, 2], idx, "root height (m)", (160, 160, 160))
        _log_jitter(rec, motion.dof_pos_rad, idx, fps)
        for name, err in (keypoint_errors_m or {}).items():
            _series(rec, "timeseries/keypoint_error_m/" + "/".join(rr.escape_entity_path_part(p) for p in name.split("/")), err, idx, name, None)
        if prediction is not None:
            pal = joint_palette(motion.joint_names)
            for k, name in enumerate(motion.joint_names):
                _series(rec, _entity("timeseries/wm_pred", name), np.asarray(prediction)[:, k], idx, f"{name} (pred)", pal[k], width=1.0)
    if labels is not None:
        log_labels(rec, labels)


def _log_jitter(rec, dof_pos_rad: np.ndarray, idx, fps: float) -> None:
    """Per-frame jitter (the largest |second difference| over the joints) and the flip markers."""
    from wmlabel.retarget.metrics import FLIP_THRESHOLD_RAD, flip_frames, second_difference

    acc = second_difference(dof_pos_rad).max(axis=1, initial=0.0)
    _series(rec, "timeseries/retarget_jitter/max_second_difference_rad", acc, idx, "max |2nd difference| (rad/frame²)", _ORANGE)
    _series(rec, "timeseries/retarget_jitter/flip_threshold_rad", np.full(len(acc), FLIP_THRESHOLD_RAD), idx,
            "flip threshold", (150, 150, 150), width=1.0)
    flips = flip_frames(dof_pos_rad)
    _state_lane(rec, "quality/flips", ["flip" if f else "smooth" for f in flips], fps,
                {"flip": (f"flip (> {FLIP_THRESHOLD_RAD} rad/frame²)", _RED), "smooth": ("smooth", (200, 200, 200))})


def _series(rec, entity: str, values: np.ndarray, idx, name: str, color, width: float = 1.5) -> None:
    rec.log(entity, rr.SeriesLines(names=[name], colors=None if color is None else [tuple(int(c) for c in color)], widths=[width]), static=True)
    rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def _log_com(rec, com: np.ndarray, labels, fps: float) -> None:
    """CoM, its projection P(t) on the ground, and the drop line between them."""
    T = len(com)
    idx = _indexes(np.arange(T), fps)
    if labels is not None:
        inside = np.asarray(labels.com_in_support, dtype=bool)
        proj_rgb = np.where(inside[:, None], np.array(_GREEN), np.array(_ORANGE)).astype(np.uint8)
        wl = np.asarray(labels.weightless_interval, dtype=bool)
        com_labels = np.where(wl, "CoM · weightless interval", "CoM")
        com_rgb = np.where(wl[:, None], np.array(_RED), np.array((30, 30, 30))).astype(np.uint8)
    else:
        proj_rgb = np.tile(np.array((120, 120, 120), np.uint8), (T, 1))
        com_labels = np.full(T, "CoM")
        com_rgb = np.tile(np.array((30, 30, 30), np.uint8), (T, 1))
    proj = com.copy()
    proj[:, 2] = GROUND_Z_M
    rec.log("world/com", rr.Points3D.from_fields(radii=[0.03], show_labels=True), static=True)
    rec.send_columns("world/com", indexes=idx, columns=rr.Points3D.columns(positions=com, colors=com_rgb, labels=list(com_labels)))
    rec.log("world/com/projection", rr.Points3D.from_fields(radii=[0.025]), static=True)
    rec.send_columns("world/com/projection", indexes=idx, columns=rr.Points3D.columns(positions=proj, colors=proj_rgb))
    rec.log("world/com/drop", rr.LineStrips3D.from_fields(radii=[0.004], colors=[(90, 90, 90)]), static=True)
    rec.send_columns("world/com/drop", indexes=idx, columns=rr.LineStrips3D.columns(strips=list(np.stack([com, proj], axis=1))))


def _state_lane(rec, entity: str, values: list[str], fps: float, config: dict[str, tuple]) -> None:
    """A state timeline lane: one StateChange per change of ``values`` (per frame); '' = a gap."""
    vals = np.asarray(values, dtype=object)
    if len(vals) == 0:
        return
    change = np.flatnonzero(np.concatenate([[True], vals[1:] != vals[:-1]]))
    rec.log(entity, rr.StateConfiguration(values=list(config), labels=[c[0] for c in config.values()], colors=[_rgba(c[1]) for c in config.values()]), static=True)
    rec.send_columns(entity, indexes=_indexes(change, fps), columns=rr.StateChange.columns(state=[str(v) for v in vals[change]]))


def log_labels(rec: rr.RecordingStream, labels) -> None:
    """Contacts, support polygon, the weightless interval and the per-joint states of a labels clip."""
    motion = labels.motion
    T, fps = motion.num_frames, motion.fps
    idx = _indexes(np.arange(T), fps)

    # contacts: variable count per frame -> partition by the per-frame counts
    counts = [len(p) for p in labels.contact_points_m]
    pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in labels.contact_points_m]) if T else np.zeros((0, 3))
    nrm = np.concatenate([np.asarray(n, dtype=np.float64).reshape(-1, 3) for n in labels.contact_normals]) if T else np.zeros((0, 3))
    bodies = [b for frame in labels.contact_point_bodies for b in frame]
    supporting = [set(s) for s in labels.supporting_bodies]
    sup_flags = np.array([b in supporting[t] for t, frame in enumerate(labels.contact_point_bodies) for b in frame], dtype=bool)
    pt_rgb = np.where(sup_flags[:, None], np.array(_GREEN), np.array(_ORANGE)).astype(np.uint8).reshape(-1, 3)
    rec.log("world/contacts/points", rr.Points3D.from_fields(radii=[0.02], show_labels=False), static=True)
    rec.send_columns("world/contacts/points", indexes=idx, columns=rr.Points3D.columns(positions=pts, colors=pt_rgb, labels=bodies).partition(counts))
    rec.log("world/contacts/normals", rr.Arrows3D.from_fields(radii=[0.006]), static=True)
    rec.send_columns("world/contacts/normals", indexes=idx, columns=rr.Arrows3D.columns(origins=pts, vectors=nrm * NORMAL_LENGTH_M, colors=pt_rgb).partition(counts))

    # support polygon S(t): a closed strip on the ground, green when P(t) is inside
    inside = np.asarray(labels.com_in_support, dtype=bool)
    strips, strip_counts, strip_rgb = [], [], []
    for t, poly in enumerate(labels.support_polygon_xy_m):
        poly = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        if len(poly) == 0:
            strip_counts.append(0)
            continue
        ring = np.concatenate([poly, poly[:1]])
        strips.append(np.column_stack([ring, np.full(len(ring), GROUND_Z_M)]))
        strip_counts.append(1)
        strip_rgb.append(_GREEN if inside[t] else _ORANGE)
    rec.log("world/support_polygon", rr.LineStrips3D.from_fields(radii=[0.006]), static=True)
    rec.send_columns(
        "world/support_polygon",
        indexes=idx,
        columns=rr.LineStrips3D.columns(strips=strips, colors=np.asarray(strip_rgb, dtype=np.uint8).reshape(-1, 3)).partition(strip_counts),
    )

    # the interval and the states as lanes of the state timeline (a highlighted span)
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    _state_lane(rec, "states/weightless_interval", ["weightless" if w else "supported" for w in wl], fps, {"weightless": ("weightless interval", _RED), "supported": ("outside the interval", (200, 200, 200))})
    _state_lane(rec, "states/com_in_support", ["in" if i else "out" for i in inside], fps, {"in": ("P(t) in S(t)", _GREEN), "out": ("P(t) outside S(t)", _ORANGE)})
    js = joint_states(labels.wm_target)
    for k, name in enumerate(motion.joint_names):
        lane = ["weightless" if s == STATE_WEIGHTLESS else "active" for s in js[:, k]]
        _state_lane(rec, _entity("states/joints", name), lane, fps, {"active": ("active", _BLUE), "weightless": ("weightless", _RED)})
    contact_set = sorted({b for frame in labels.contact_bodies for b in frame})
    for body in contact_set:
        lane = ["supporting" if body in supporting[t] else ("contact" if body in labels.contact_bodies[t] else "") for t in range(T)]
        _state_lane(rec, _entity("states/contacts", body), lane, fps, {"supporting": ("supporting contact", _GREEN), "contact": ("contact", _ORANGE)})

    # wm_target per joint, plus the interval as a wide translucent step under them
    pal = joint_palette(motion.joint_names)
    for k, name in enumerate(motion.joint_names):
        _series(rec, _entity("timeseries/wm_target", name), labels.wm_target[:, k], idx, name, pal[k])
    rec.log("timeseries/weightless_interval", rr.SeriesLines(names=["weightless interval"], colors=[(220, 45, 40, 90)], widths=[8.0]), static=True)
    rec.send_columns("timeseries/weightless_interval", indexes=idx, columns=rr.Scalars.columns(scalars=wl.astype(np.float64)))
    spans = intervals(wl)
    if spans:
        text = ", ".join(f"frames {a}–{b - 1} ({a / fps:.2f}–{(b - 1) / fps:.2f} s)" for a, b in spans)
        rec.log("notes", rr.TextDocument(f"weightless interval: {text}"), static=True)


def log_human_motion(rec: rr.RecordingStream, human, *, entity: str = "world/human", offset_m=(0.0, 0.0, 0.0), frame_fps: float | None = None) -> None:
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
    rec.log(f"{entity}/joints", rr.Points3D.from_fields(radii=[0.025], colors=[_HUMAN_RGB], labels=list(human.joint_names), show_labels=False), static=True)
    rec.send_columns(f"{entity}/joints", indexes=idx, columns=rr.Points3D.columns(positions=pos.reshape(-1, 3)).partition([J] * T))
    if bones:
        parents = np.array([p for p, _ in bones])
        children = np.array([c for _, c in bones])
        segs = np.stack([pos[:, parents], pos[:, children]], axis=2).reshape(-1, 2, 3)
        rec.log(f"{entity}/bones", rr.LineStrips3D.from_fields(radii=[0.012], colors=[(110, 110, 110)]), static=True)
        rec.send_columns(f"{entity}/bones", indexes=idx, columns=rr.LineStrips3D.columns(strips=list(segs)).partition([len(bones)] * T))


# ---------------------------------------------------------------------------- layout


def blueprint(inputs) -> rrb.Blueprint:
    """The default layout: 3D view left; state lanes and the time series right."""
    right: list = []
    if inputs.labels is not None:
        right.append(rrb.StateTimelineView(origin="states", name="weightless states"))
        wm_contents = ["timeseries/wm_target/**", "timeseries/weightless_interval"]
        if inputs.prediction is not None:
            wm_contents.append("timeseries/wm_pred/**")
        right.append(rrb.TimeSeriesView(origin="timeseries", contents=wm_contents, name="wm_target" + (" vs wm_pred" if inputs.prediction is not None else "")))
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
        log_robot_motion(rec, motion, profile, inputs.labels, inputs.prediction, keypoint_errors_m=inputs.keypoint_errors_m)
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
