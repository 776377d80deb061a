"""Training batches of the WM network: one epoch's augmented inputs and targets, truncated sequences of them.

Per clip and epoch the weightless interval is shifted by ±Δt (paper: Δt = 20 timesteps) and the future
offset δ is drawn (``wmtrain.windows``); sequences of ``sequence_frames`` timesteps are then drawn with
clips in proportion to their length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmtrain import data as wdata
from wmtrain import windows as ww
from wmtrain.wm.config import WMConfig


@dataclass
class EpochData:
    """The training clips' inputs and augmented targets for one epoch."""

    inputs: list[np.ndarray]  # per clip (T, D) float32
    targets: list[np.ndarray]  # per clip (T, K) float32
    shifts: list[tuple[int, int]]  # per clip (start, end) interval shift in timesteps


def make_epoch_data(clips: list[wdata.ClipData], config: WMConfig, rng: np.random.Generator) -> EpochData:
    """Per clip: shift the interval by ±Δt (the joints' weightless set unchanged), draw δ, build x_t."""
    spec = config.window_spec()
    xs, ys, shifts = [], [], []
    for c in clips:
        s, e = ww.sample_interval_shift(config.interval_shift_frames, rng)
        y, _ = ww.shift_interval_targets(c.wm_target, c.weightless_interval, s, e)
        d = ww.sample_offsets(c.num_frames, config.max_future_offset_frames, rng, config.future_offset_per)
        xs.append(ww.build_inputs(c.q_rad, spec, d))
        ys.append(y)
        shifts.append((s, e))
    return EpochData(xs, ys, shifts)


def sequence_starts(lengths: list[int], sequence_frames: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` (clip, start) pairs: clips drawn in proportion to their length, starts uniform in
    [0, T − L] (0 for clips shorter than L, which are padded)."""
    lengths = np.asarray(lengths, dtype=np.float64)
    clip = rng.choice(len(lengths), size=count, p=lengths / lengths.sum())
    span = np.maximum(lengths[clip] - sequence_frames, 0).astype(np.int64)
    start = (rng.random(count) * (span + 1)).astype(np.int64)
    return np.stack([clip, start], axis=1)


def gather_batch(ep: EpochData, pairs: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack sequences (clip, start) into (B, L, D) inputs, (B, L, K) targets, (B, L) mask."""
    B = len(pairs)
    D, K = ep.inputs[0].shape[1], ep.targets[0].shape[1]
    x = np.zeros((B, L, D), np.float32)
    y = np.ones((B, L, K), np.float32)
    m = np.zeros((B, L), bool)
    for b, (ci, s) in enumerate(pairs):
        xi, yi = ep.inputs[ci][s : s + L], ep.targets[ci][s : s + L]
        n = len(xi)
        x[b, :n], y[b, :n], m[b, :n] = xi, yi, True
        if n < L:  # pad by repeating the last step (masked out of the loss)
            x[b, n:] = xi[-1]
    return x, y, m
