"""A labels clip in a recording: contacts, the support polygon S(t), the interval I and per-joint states as
state-timeline lanes, and ``wm_target`` per joint as time series (world frame Z-up, metres)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from wmlabel.viz.poses import STATE_WEIGHTLESS, intervals, joint_states
from wmlabel.viz.rerun_base import (
    BLUE,
    GREEN,
    GROUND_Z_M,
    LIGHT_GREY,
    ORANGE,
    RED,
    entity_path,
    joint_palette,
    log_series,
    log_state_lane,
    time_indexes,
)

NORMAL_LENGTH_M = 0.12  # drawn length of a contact normal


def log_labels(rec: rr.RecordingStream, labels) -> None:
    """Contacts, support polygon, the weightless interval and the per-joint states of a labels clip."""
    motion = labels.motion
    idx = time_indexes(np.arange(motion.num_frames), motion.fps)
    _log_contacts(rec, labels, idx)
    _log_support_polygon(rec, labels, idx)
    _log_state_lanes(rec, labels)
    _log_wm_target(rec, labels, idx)


def _log_contacts(rec, labels, idx) -> None:
    """Contact points (green when the body supports, orange otherwise) and their normals; the number of
    contacts varies per frame, so the columns are partitioned by the per-frame counts."""
    T = labels.motion.num_frames
    counts = [len(p) for p in labels.contact_points_m]
    pts = np.zeros((0, 3))
    nrm = np.zeros((0, 3))
    if T:
        pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in labels.contact_points_m])
        nrm = np.concatenate([np.asarray(n, dtype=np.float64).reshape(-1, 3) for n in labels.contact_normals])
    bodies = [b for frame in labels.contact_point_bodies for b in frame]
    supporting = [set(s) for s in labels.supporting_bodies]
    sup_flags = np.array(
        [b in supporting[t] for t, frame in enumerate(labels.contact_point_bodies) for b in frame], dtype=bool
    )
    pt_rgb = np.where(sup_flags[:, None], np.array(GREEN), np.array(ORANGE)).astype(np.uint8).reshape(-1, 3)
    rec.log("world/contacts/points", rr.Points3D.from_fields(radii=[0.02], show_labels=False), static=True)
    rec.send_columns(
        "world/contacts/points",
        indexes=idx,
        columns=rr.Points3D.columns(positions=pts, colors=pt_rgb, labels=bodies).partition(counts),
    )
    rec.log("world/contacts/normals", rr.Arrows3D.from_fields(radii=[0.006]), static=True)
    rec.send_columns(
        "world/contacts/normals",
        indexes=idx,
        columns=rr.Arrows3D.columns(origins=pts, vectors=nrm * NORMAL_LENGTH_M, colors=pt_rgb).partition(counts),
    )


def _log_support_polygon(rec, labels, idx) -> None:
    """S(t) as a closed strip just above the ground, green when P(t) is inside it, orange when not."""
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
        strip_rgb.append(GREEN if inside[t] else ORANGE)
    rec.log("world/support_polygon", rr.LineStrips3D.from_fields(radii=[0.006]), static=True)
    colors = np.asarray(strip_rgb, dtype=np.uint8).reshape(-1, 3)
    rec.send_columns(
        "world/support_polygon",
        indexes=idx,
        columns=rr.LineStrips3D.columns(strips=strips, colors=colors).partition(strip_counts),
    )


def _log_state_lanes(rec, labels) -> None:
    """The interval I, P(t) ∈ S(t), each joint's state and each contact body as lanes of the state timeline."""
    motion = labels.motion
    fps = motion.fps
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    inside = np.asarray(labels.com_in_support, dtype=bool)
    log_state_lane(
        rec,
        "states/weightless_interval",
        ["weightless" if w else "supported" for w in wl],
        fps,
        {"weightless": ("weightless interval", RED), "supported": ("outside the interval", LIGHT_GREY)},
    )
    log_state_lane(
        rec,
        "states/com_in_support",
        ["in" if i else "out" for i in inside],
        fps,
        {"in": ("P(t) in S(t)", GREEN), "out": ("P(t) outside S(t)", ORANGE)},
    )
    js = joint_states(labels.wm_target)
    joint_config = {"active": ("active", BLUE), "weightless": ("weightless", RED)}
    for k, name in enumerate(motion.joint_names):
        lane = ["weightless" if s == STATE_WEIGHTLESS else "active" for s in js[:, k]]
        log_state_lane(rec, entity_path("states/joints", name), lane, fps, joint_config)
    supporting = [set(s) for s in labels.supporting_bodies]
    contact_config = {"supporting": ("supporting contact", GREEN), "contact": ("contact", ORANGE)}
    for body in sorted({b for frame in labels.contact_bodies for b in frame}):
        lane = [
            "supporting" if body in supporting[t] else ("contact" if body in labels.contact_bodies[t] else "")
            for t in range(motion.num_frames)
        ]
        log_state_lane(rec, entity_path("states/contacts", body), lane, fps, contact_config)


def _log_wm_target(rec, labels, idx) -> None:
    """``wm_target`` per joint, the interval as a wide translucent step under them, and a note of its frames."""
    motion = labels.motion
    fps = motion.fps
    pal = joint_palette(motion.joint_names)
    for k, name in enumerate(motion.joint_names):
        log_series(rec, entity_path("timeseries/wm_target", name), labels.wm_target[:, k], idx, name, pal[k])
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    rec.log(
        "timeseries/weightless_interval",
        rr.SeriesLines(names=["weightless interval"], colors=[(*RED, 90)], widths=[8.0]),
        static=True,
    )
    rec.send_columns(
        "timeseries/weightless_interval", indexes=idx, columns=rr.Scalars.columns(scalars=wl.astype(np.float64))
    )
    spans = intervals(wl)
    if spans:
        text = ", ".join(f"frames {a}–{b - 1} ({a / fps:.2f}–{(b - 1) / fps:.2f} s)" for a, b in spans)
        rec.log("notes", rr.TextDocument(f"weightless interval: {text}"), static=True)
