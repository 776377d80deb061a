"""Label quality at a glance: per clip and over a dataset, the weightless share, the intervals and the gaps between
them, the bodies in contact and the scene boxes (``wmlabel info LABELS``). Pure: arrays and dicts in, dicts out.

Durations in seconds; an interval is a run of ``weightless_interval`` frames, a gap the frames between two intervals
(the clip's ends are no gaps). A clip *flickers* when an interval or a gap is shorter than ``short_s``.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from wmlabel.geometry import runs_of_true

#: intervals or gaps shorter than this flag a clip (the annotate default ``min_interval_duration_s``)
SHORT_S = 0.2


def clip_quality(
    clip_id: str,
    fps: float,
    interval: np.ndarray,
    contact_bodies: list[list[str]],
    scene: dict | None,
    short_s: float = SHORT_S,
) -> dict:
    """Statistics of one labelled clip.

    ``interval`` (T,) bool weightless frames; ``contact_bodies`` per frame the bodies in contact; ``scene`` the labels'
    ``metadata["scene"]`` (``Scene.to_dict()``) or None. Returns ``clip_id``, ``num_frames``, ``duration_s``,
    ``weightless_fraction``, ``intervals`` (count), ``interval_s`` (each interval's [start, end) in s),
    ``shortest_interval_s`` and ``shortest_gap_s`` (None without one), ``flicker`` (an interval or gap < ``short_s``),
    ``contact_bodies`` ({body: share of frames in contact}, most frequent first) and ``boxes`` (the scene's boxes:
    name, kind, top height and size in m)."""
    mask = np.asarray(interval, dtype=bool)
    T = len(mask)
    runs = runs_of_true(mask)
    lengths = [(e - s) / fps for s, e in runs]
    gaps = [(s1 - e0) / fps for (_, e0), (s1, _) in zip(runs, runs[1:])]
    counts = Counter(b for frame in contact_bodies for b in set(frame))
    shortest = min(lengths) if lengths else None
    gap = min(gaps) if gaps else None
    return {
        "clip_id": clip_id,
        "num_frames": int(T),
        "duration_s": T / fps if fps else 0.0,
        "weightless_fraction": float(mask.mean()) if T else 0.0,
        "intervals": len(runs),
        "interval_s": [[s / fps, e / fps] for s, e in runs],
        "shortest_interval_s": shortest,
        "shortest_gap_s": gap,
        "flicker": bool((shortest is not None and shortest < short_s) or (gap is not None and gap < short_s)),
        "contact_bodies": {b: n / T for b, n in counts.most_common()} if T else {},
        "boxes": scene_boxes(scene),
    }


def scene_boxes(scene: dict | None) -> list[dict]:
    """The boxes of a scene dict: name, kind, top height above the ground (m, the highest corner) and full size (m)."""
    if not scene:
        return []
    from wmlabel.scene.model import Scene

    out = []
    for box in Scene.from_dict(scene).boxes:
        R = box.rotation_matrix()
        half = np.asarray(box.half_size_m, dtype=np.float64)
        top = float(box.center_m[2] + np.abs(R[2]) @ half)
        out.append({"name": box.name, "kind": box.kind, "top_m": top, "size_m": (2 * half).tolist()})
    return out


def dataset_quality(clips: list[dict], short_s: float = SHORT_S) -> dict:
    """Statistics over clips of :func:`clip_quality`: clip and frame counts, the frame-weighted weightless share,
    intervals in all, clips without any, the flickering clips, the shortest interval and gap of all, per body the
    number of clips it touches the scene in, and per box name the number of clips with such a box."""
    frames = sum(c["num_frames"] for c in clips)
    weightless = sum(c["weightless_fraction"] * c["num_frames"] for c in clips)
    lengths = [c["shortest_interval_s"] for c in clips if c["shortest_interval_s"] is not None]
    gaps = [c["shortest_gap_s"] for c in clips if c["shortest_gap_s"] is not None]
    bodies = Counter(b for c in clips for b in c["contact_bodies"])
    boxes = Counter(b["name"] for c in clips for b in c["boxes"])
    return {
        "clips": len(clips),
        "num_frames": frames,
        "duration_s": sum(c["duration_s"] for c in clips),
        "weightless_fraction": weightless / frames if frames else 0.0,
        "intervals": sum(c["intervals"] for c in clips),
        "clips_without_interval": [c["clip_id"] for c in clips if c["intervals"] == 0],
        "flickering_clips": [c["clip_id"] for c in clips if c["flicker"]],
        "short_s": short_s,
        "shortest_interval_s": min(lengths) if lengths else None,
        "shortest_gap_s": min(gaps) if gaps else None,
        "contact_bodies": dict(bodies.most_common()),
        "boxes": dict(boxes.most_common()),
    }
