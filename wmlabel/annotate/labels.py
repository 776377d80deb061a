"""The weightless interval I, the WM target, and the per-clip summary."""

from __future__ import annotations

import numpy as np

from wmlabel.geometry import runs_of_true


def weightless_interval(com_in_support: np.ndarray, nonfoot_contact: np.ndarray) -> np.ndarray:
    """The paper's I = {t | P(t) ∉ S(t), C(t) ≠ ∅}, with C(t) read as "a body other than the feet
    touches the scene" (the paper's sentence before the formula). (T,) bool, exact: the ±Δt shift
    is training-time augmentation."""
    return ~np.asarray(com_in_support, dtype=bool) & np.asarray(nonfoot_contact, dtype=bool)


def wm_target(interval: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(T, K) float32: inside I, 1 for j ∈ A(t) and 0 for j ∈ W(t); outside I every joint is 1."""
    return np.where(np.asarray(interval, dtype=bool)[:, None], np.asarray(active, dtype=bool), True).astype(np.float32)


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] (inclusive frame indices, as the summary reports them) of each run of True: the half-open
    runs of :func:`wmlabel.geometry.runs_of_true` with ``last = stop - 1``."""
    return [(start, stop - 1) for start, stop in runs_of_true(mask)]


def summarize(labels) -> dict:
    """The per-clip summary stored in labels ``metadata["summary"]`` and printed by the CLI.

    Interval start/end are frame indices (inclusive) and seconds; with several runs, ``start``
    is the first run's start and ``end`` the last run's end, and ``segments`` lists them all."""
    fps = float(labels.motion.fps)
    T = labels.num_frames
    segs = segments(labels.weightless_interval)
    names = list(labels.motion.joint_names)
    weightless_ever = np.any(np.asarray(labels.wm_target) < 0.5, axis=0)
    bodies: list[str] = []
    for fb in labels.contact_bodies:
        for b in fb:
            if b not in bodies:
                bodies.append(b)
    supp: list[str] = []
    for fb in labels.supporting_bodies:
        for b in fb:
            if b not in supp:
                supp.append(b)
    n_in = int(np.count_nonzero(labels.weightless_interval))
    return {
        "clip_id": labels.motion.clip_id,
        "num_frames": int(T),
        "fps": fps,
        "interval_start_frame": segs[0][0] if segs else None,
        "interval_end_frame": segs[-1][1] if segs else None,
        "interval_start_s": segs[0][0] / fps if segs else None,
        "interval_end_s": segs[-1][1] / fps if segs else None,
        "segments": [[s, e] for s, e in segs],
        "weightless_frames": n_in,
        "weightless_fraction": n_in / T if T else 0.0,
        "contact_bodies": bodies,
        "supporting_bodies": supp,
        "joints_ever_weightless": [n for n, w in zip(names, weightless_ever) if w],
    }
