"""Validation metrics of predicted relaxation levels against the labels (numpy, per clip).

A joint is *weightless* at a timestep when its level is below 0.5 (target or prediction). The
clip's weightless interval, for IoU and timing, is the set of timesteps where at least one joint is
weightless — for the target that is the labelled interval I restricted to the frames where some
joint actually relaxes (a frame of I whose joints all stay active cannot be told apart by w).
Frames are timesteps of the 50 Hz grid.
"""

from __future__ import annotations

import math

import numpy as np

from wmtrain.windows import interval_segments

THRESHOLD = 0.5


def bce(pred: np.ndarray, target: np.ndarray, eps: float = 1e-7) -> float:
    p = np.clip(np.asarray(pred, dtype=np.float64), eps, 1 - eps)
    t = np.asarray(target, dtype=np.float64)
    return float(-(t * np.log(p) + (1 - t) * np.log(1 - p)).mean())


def smoothness(pred: np.ndarray) -> float:
    """(1/K) Σ_i Σ_t (w_{t,i} − w_{t−1,i})² over the whole clip."""
    w = np.asarray(pred, dtype=np.float64)
    return float(((w[1:] - w[:-1]) ** 2).sum() / w.shape[1]) if len(w) > 1 else 0.0


def joint_accuracy(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(K,) share of timesteps where the weightless state (level < 0.5) is predicted right."""
    return ((np.asarray(pred) < THRESHOLD) == (np.asarray(target) < THRESHOLD)).mean(axis=0)


def joint_counts(pred: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tp, fp, fn) per joint for the positive class "weightless"."""
    p = np.asarray(pred) < THRESHOLD
    t = np.asarray(target) < THRESHOLD
    return (p & t).sum(0), (p & ~t).sum(0), (~p & t).sum(0)


def f1_from_counts(tp, fp, fn) -> np.ndarray:
    """F1 per joint; NaN where the joint is never weightless in target or prediction (undefined)."""
    tp, fp, fn = (np.asarray(a, dtype=np.float64) for a in (tp, fp, fn))
    denom = 2 * tp + fp + fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, 2 * tp / np.where(denom > 0, denom, 1), np.nan)


def weightless_frames(w: np.ndarray) -> np.ndarray:
    """(T,) bool: at least one joint below 0.5."""
    return (np.asarray(w) < THRESHOLD).any(axis=1)


def interval_iou(pred: np.ndarray, target: np.ndarray) -> float:
    """|I_pred ∩ I_target| / |I_pred ∪ I_target| of the clip's weightless timesteps (1 when both empty)."""
    a, b = weightless_frames(pred), weightless_frames(target)
    union = (a | b).sum()
    return 1.0 if union == 0 else float((a & b).sum() / union)


def timing_errors(pred: np.ndarray, target: np.ndarray) -> dict:
    """Onset and offset errors (frames, predicted − target) of each target interval segment.

    Each target segment is matched with the predicted segment that overlaps it most; a target
    segment with no overlapping prediction is *missed*, a predicted segment overlapping no target
    segment is *spurious*. Returns lists ``onset_frames``/``offset_frames`` (signed) and counts.
    """
    ps = interval_segments(weightless_frames(pred))
    ts = interval_segments(weightless_frames(target))
    onset, offset, matched = [], [], set()
    missed = 0
    for a, b in ts:
        best, best_ov = None, 0
        for j, (c, d) in enumerate(ps):
            ov = min(b, d) - max(a, c) + 1
            if ov > best_ov:
                best, best_ov = j, ov
        if best is None:
            missed += 1
            continue
        matched.add(best)
        onset.append(ps[best][0] - a)
        offset.append(ps[best][1] - b)
    spurious = sum(
        1 for j, (c, d) in enumerate(ps) if j not in matched and not any(min(b, d) >= max(a, c) for a, b in ts)
    )
    return {
        "onset_frames": onset,
        "offset_frames": offset,
        "missed": missed,
        "spurious": spurious,
        "target_segments": len(ts),
    }


def clip_metrics(pred: np.ndarray, target: np.ndarray) -> dict:
    """Every metric of one clip (pred, target: (T, K) in [0, 1])."""
    tp, fp, fn = joint_counts(pred, target)
    timing = timing_errors(pred, target)
    return {
        "bce": bce(pred, target),
        "smoothness": smoothness(pred),
        "interval_iou": interval_iou(pred, target),
        "joint_accuracy": joint_accuracy(pred, target).tolist(),
        "tp": tp.tolist(),
        "fp": fp.tolist(),
        "fn": fn.tolist(),
        **timing,
        "num_frames": int(len(pred)),
    }


def _nanmean(values) -> float:
    v = np.asarray(list(values), dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def aggregate(per_clip: dict[str, dict], joint_names: list[str]) -> dict:
    """Dataset-level metrics from :func:`clip_metrics` of each clip.

    BCE and accuracy are frame-weighted, F1 pools the counts of all clips per joint, IoU and
    smoothness are means over clips, timing errors are mean absolute errors over matched segments.
    """
    if not per_clip:
        return {}
    clips = list(per_clip.values())
    n = np.array([c["num_frames"] for c in clips], dtype=np.float64)
    acc = np.average(np.array([c["joint_accuracy"] for c in clips]), axis=0, weights=n)
    tp, fp, fn = (np.sum([c[k] for c in clips], axis=0) for k in ("tp", "fp", "fn"))
    f1 = f1_from_counts(tp, fp, fn)
    onset = [e for c in clips for e in c["onset_frames"]]
    offset = [e for c in clips for e in c["offset_frames"]]
    return {
        "bce": float(np.average([c["bce"] for c in clips], weights=n)),
        "smoothness": float(np.mean([c["smoothness"] for c in clips])),
        "interval_iou": float(np.mean([c["interval_iou"] for c in clips])),
        "interval_iou_min": float(np.min([c["interval_iou"] for c in clips])),
        "accuracy": float(acc.mean()),
        "f1": _nanmean(f1),
        "joint_accuracy": {n_: float(a) for n_, a in zip(joint_names, acc)},
        "joint_f1": {n_: (None if not np.isfinite(v) else float(v)) for n_, v in zip(joint_names, f1)},
        "onset_mae_frames": _nanmean(np.abs(onset)) if onset else math.nan,
        "offset_mae_frames": _nanmean(np.abs(offset)) if offset else math.nan,
        "onset_mean_frames": _nanmean(onset) if onset else math.nan,
        "offset_mean_frames": _nanmean(offset) if offset else math.nan,
        "missed_segments": int(sum(c["missed"] for c in clips)),
        "spurious_segments": int(sum(c["spurious"] for c in clips)),
        "clips": len(clips),
    }
