"""Where episodes start: the first frame, a uniform phase, or BeyondMimic's adaptive sampling.

Adaptive sampling (BeyondMimic, "adaptive sampling" of the start phase): each clip is cut into bins of
``bin_s``; when an episode fails in bin b, a running failure count c_b (exponential moving average with
weight α of the newest batch) rises. Starts are drawn from

    P(b) ∝ Σ_{k=0}^{K−1} λ^k · c_{b+k} + u / B

(K = ``kernel_size``, λ = ``kernel_decay``, u = ``uniform_ratio``, B bins): a failure in bin b also raises
the bins just before it, where the recovery has to start; the uniform floor keeps every bin alive (and makes
the distribution uniform before any failure). The
frame is then uniform inside the bin. Falls concentrate samples where the policy cannot yet go on.
``first_frame_ratio`` of the episodes start at the first frame instead, whatever the mode.
"""

from __future__ import annotations

import numpy as np

from .config import StartSamplingConfig


class StartSampler:
    """Start frames (local to each clip) for clips of ``lengths`` control steps of period ``dt_s``."""

    def __init__(self, cfg: StartSamplingConfig, lengths: np.ndarray, dt_s: float):
        self.cfg = cfg
        self.lengths = np.asarray(lengths, dtype=np.int64)
        per_bin = max(1, int(round(cfg.bin_s / dt_s)))
        self.frames_per_bin = per_bin
        self.num_bins = np.maximum(1, np.ceil((self.lengths - 1) / per_bin).astype(np.int64))
        self.failures = [np.zeros(b) for b in self.num_bins]

    def bin_of(self, clip: int, frame: np.ndarray) -> np.ndarray:
        return np.minimum(np.asarray(frame) // self.frames_per_bin, self.num_bins[clip] - 1)

    def probabilities(self, clip: int) -> np.ndarray:
        """P(bin) of one clip (sums to 1)."""
        c, B = self.cfg, int(self.num_bins[clip])
        kernel = c.kernel_decay ** np.arange(c.kernel_size)
        padded = np.concatenate([self.failures[clip], np.zeros(c.kernel_size - 1)])
        p = np.array([np.dot(kernel, padded[b : b + c.kernel_size]) for b in range(B)]) + c.uniform_ratio / B
        return p / p.sum()

    def sample(self, rng: np.random.Generator, clips: np.ndarray) -> np.ndarray:
        """One start frame (local index in [0, T_c − 2]) per entry of ``clips``."""
        clips = np.asarray(clips, dtype=np.int64)
        out = np.zeros(len(clips), dtype=np.int64)
        mode = self.cfg.mode
        for c in np.unique(clips):
            idx = np.nonzero(clips == c)[0]
            last = max(int(self.lengths[c]) - 2, 0)
            if mode == "start" or last == 0:
                continue
            if mode == "uniform":
                out[idx] = rng.integers(0, last + 1, size=len(idx))
                continue
            bins = rng.choice(int(self.num_bins[c]), size=len(idx), p=self.probabilities(c))
            lo = bins * self.frames_per_bin
            out[idx] = np.minimum(lo + rng.integers(0, self.frames_per_bin, size=len(idx)), last)
        if self.cfg.first_frame_ratio > 0.0:
            out[rng.random(len(out)) < self.cfg.first_frame_ratio] = 0
        return out

    def record_failures(self, clips: np.ndarray, frames: np.ndarray, failed: np.ndarray) -> None:
        """Episodes that just ended, in clip ``clips`` at local frame ``frames``; ``failed`` marks falls."""
        if self.cfg.mode != "adaptive":
            return
        a = self.cfg.ema_alpha
        clips, frames, failed = np.asarray(clips), np.asarray(frames), np.asarray(failed, dtype=bool)
        for c in np.unique(clips):
            sel = clips == c
            counts = np.bincount(self.bin_of(c, frames[sel & failed]), minlength=int(self.num_bins[c]))
            self.failures[c] = (1.0 - a) * self.failures[c] + a * counts
