"""Rest detection: when a body stays still long enough to be resting on something.

Frame intervals are half-open ``[start, stop)`` (:func:`wmlabel.geometry.runs_of_true`).
"""

from __future__ import annotations

import math

import numpy as np

from wmlabel.geometry import runs_of_true
from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics


def smoothed_speed(pos_m: np.ndarray, fps: float, window_s: float) -> np.ndarray:
    """(T,) speed (m/s) of a (T, 3) trajectory after a centred moving average over ``window_s``."""
    T = len(pos_m)
    if T < 2:
        return np.zeros(T)
    w = max(int(round(window_s * fps)), 1)
    if w > 1:
        k = np.ones(w) / w
        pad = np.pad(pos_m, ((w // 2, w - 1 - w // 2), (0, 0)), mode="edge")
        pos_m = np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(3)], axis=1)
    return np.linalg.norm(np.gradient(pos_m, 1.0 / fps, axis=0), axis=1)


def rest_intervals(speed_m_s: np.ndarray, fps: float, cfg: InferConfig) -> list[tuple[int, int]]:
    """Frame intervals [start, end) where ``speed_m_s`` stays below the rest threshold for at least
    ``min_rest_duration_s`` (gaps up to ``max_rest_gap_s`` bridged)."""
    rest = np.asarray(speed_m_s) < cfg.rest_speed_threshold_m_s
    gap = int(round(cfg.max_rest_gap_s * fps))
    for s, e in runs_of_true(~rest):
        if s > 0 and e < len(rest) and e - s <= gap:
            rest[s:e] = True
    need = max(int(math.ceil(cfg.min_rest_duration_s * fps)), 2)
    return [(s, e) for s, e in runs_of_true(rest) if e - s >= need]


def body_rest_intervals(kin: Kinematics, body: str, cfg: InferConfig) -> list[tuple[int, int]]:
    b = kin.body_id(body)
    return rest_intervals(smoothed_speed(kin.body_pos_m[:, b], kin.fps, cfg.smooth_window_s), kin.fps, cfg)


def resting_geoms(kin: Kinematics, bodies, s: int, e: int, cfg: InferConfig) -> list[int]:
    """Geoms of ``bodies`` whose body rests (origin speed below threshold) in most of [s, e)."""
    out = []
    for b in bodies:
        if b not in kin.body_names:
            continue
        sp = smoothed_speed(kin.body_pos_m[:, kin.body_id(b)], kin.fps, cfg.smooth_window_s)[s:e]
        if np.mean(sp < cfg.rest_speed_threshold_m_s) >= 0.8:
            out += kin.geoms_of([b])
    return out
