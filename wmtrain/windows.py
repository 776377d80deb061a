"""The WM network's per-timestep input windows and the interval-shift augmentation (pure numpy).

All indices are timesteps of the 50 Hz control grid (see :mod:`wmtrain.data`, which resamples).

Input at timestep t (paper, "WM Network Training" and its LSTM table)::

    x_t = [q_{t-h}, ..., q_{t-1},  q_t,  q_{t+δ}, ..., q_{t+δ+l-1}]     h = 4, l = 5

i.e. 4 past frames, the current frame and 5 future frames starting at t + δ, δ ~ U{-t̃, ..., t̃}
(an integer, drawn per sample while training; δ = 0 for validation and deployment). The vector is
frame-major: ``x[f*K:(f+1)*K]`` is frame f of the window (f = 0 the oldest past frame, f = h the
current frame), joints in profile order — 10·K = 230 values for K = 23.

Clip edges: a window index outside [0, T-1] is clamped to it, i.e. the first frame is repeated
before the clip and the last frame after it (a robot that stood still before the clip and holds its
last pose after it). The stateful deployment API (:class:`wmtrain.wm.inference.WMInference`) fills
its history the same way, so training and deployment see the same inputs at clip starts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmlabel.geometry import runs_of_true


@dataclass(frozen=True)
class WindowSpec:
    """Which frames make up one input vector (timesteps at 50 Hz)."""

    history_frames: int = 4  # h: past frames t-h .. t-1 (the paper's table: 4)
    future_frames: int = 5  # l: future frames t+δ .. t+δ+l-1
    max_future_offset_frames: int = 5  # t̃: δ ~ U{-t̃, ..., t̃} during training

    @property
    def window_frames(self) -> int:
        return self.history_frames + 1 + self.future_frames

    def input_dim(self, num_joints: int) -> int:
        return self.window_frames * num_joints


def window_indices(num_frames: int, spec: WindowSpec, offsets: np.ndarray | None = None) -> np.ndarray:
    """(T, h+1+l) frame indices of every timestep's window, clamped to the clip (edge repetition).

    ``offsets`` is δ per timestep (int, (T,)); None means δ = 0.
    """
    T = int(num_frames)
    t = np.arange(T)[:, None]
    past = np.arange(-spec.history_frames, 1)[None, :]  # -h .. 0 (0 = current)
    fut = np.arange(spec.future_frames)[None, :]
    d = np.zeros((T, 1), dtype=np.int64) if offsets is None else np.asarray(offsets, dtype=np.int64).reshape(T, 1)
    idx = np.concatenate([t + past, t + d + fut], axis=1)
    return np.clip(idx, 0, T - 1)


def build_inputs(q: np.ndarray, spec: WindowSpec, offsets: np.ndarray | None = None) -> np.ndarray:
    """x_t for every timestep of a clip: (T, K) joint positions (rad) → (T, (h+1+l)·K) float32."""
    q = np.asarray(q, dtype=np.float32)
    T, K = q.shape
    return q[window_indices(T, spec, offsets)].reshape(T, spec.window_frames * K)


def sample_offsets(num_frames: int, max_offset_frames: int, rng: np.random.Generator, per: str = "step") -> np.ndarray:
    """δ per timestep, uniform on the integers -t̃ .. t̃: drawn per timestep (``per="step"``, the
    paper's "per sample") or once for the whole clip (``per="clip"``)."""
    if max_offset_frames <= 0:
        return np.zeros(num_frames, dtype=np.int64)
    if per == "clip":
        return np.full(num_frames, rng.integers(-max_offset_frames, max_offset_frames + 1), dtype=np.int64)
    if per != "step":
        raise ValueError(f"offset mode must be 'step' or 'clip', got {per!r}")
    return rng.integers(-max_offset_frames, max_offset_frames + 1, size=num_frames)


# ------------------------------------------------------------------ interval augmentation


def interval_segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a (T,) bool array as **inclusive** (first, last) frame pairs: the half-open runs of
    :func:`wmlabel.geometry.runs_of_true` with ``stop - 1`` as the end (the interval [a, b] of the ±Δt shift)."""
    return [(start, stop - 1) for start, stop in runs_of_true(mask)]


def shift_interval_targets(
    target: np.ndarray, interval: np.ndarray, shift_start_frames: int, shift_end_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's ±Δt augmentation: move the start and end of every weightless interval segment.

    Each segment [a, b] of ``interval`` becomes [a + shift_start, b + shift_end] (clamped to the clip;
    a segment never shrinks below one frame). The joints' weightless set is unchanged: a frame f of
    the new segment takes the targets of the nearest frame of the old one, clip(f, a, b) — so frames
    added before the interval get the weightless set of its first frame, frames added after it that
    of its last frame, and frames dropped from it become fully active (1), as outside any interval.

    ``target`` (T, K) in [0, 1], ``interval`` (T,) bool → (new target (T, K) float32, new interval).
    """
    target = np.asarray(target, dtype=np.float32)
    T = len(target)
    interval = np.asarray(interval, dtype=bool)
    out = target.copy()
    out[interval] = 1.0
    new_interval = np.zeros(T, dtype=bool)
    for a, b in interval_segments(interval):
        na = int(np.clip(a + shift_start_frames, 0, T - 1))
        nb = int(np.clip(b + shift_end_frames, 0, T - 1))
        if na > nb:  # the shifts crossed: keep one frame at their midpoint
            na = nb = (na + nb) // 2
        frames = np.arange(na, nb + 1)
        src = np.clip(frames, a, b)
        out[frames] = np.minimum(out[frames], target[src])
        new_interval[frames] = True
    return out, new_interval


def sample_interval_shift(max_shift_frames: int, rng: np.random.Generator) -> tuple[int, int]:
    """(start shift, end shift), each uniform on the integers -Δt .. Δt."""
    if max_shift_frames <= 0:
        return 0, 0
    s, e = rng.integers(-max_shift_frames, max_shift_frames + 1, size=2)
    return int(s), int(e)
