"""Smoothing of retargeted robot motion: downsample, median filter, causal moving average, interpolate back.

The paper (Sec. "Retargeting with Smoothing"): *"a smoothing pipeline that first downsamples the
sequence to reduce redundancy, then applies a causal moving average to suppress high-frequency
oscillations, and finally uses a median filter to remove spike-like artifacts while preserving
salient motion features. Interpolation restores the original frame rate."*

What this module does, per clip (see ``docs/smooth.md`` for the reasoning):

1. **Downsample** by an integer factor ``f`` (given, or the integer nearest ``fps / target_fps``).
   By default each block of ``f`` frames is averaged and stamped at the block's centre time (a box
   anti-alias filter, so jitter does not alias into the slow signal); ``"pick"`` keeps every f-th frame.
2. **Median filter** of window ``m`` samples (centred, no delay) removes isolated spikes.
3. **Causal moving average** of window ``w`` samples: ``y[i] = mean(x[i-w+1 .. i])``. It delays the
   signal by ``(w - 1) / 2`` samples = ``(w - 1) / 2 · f`` frames at the original rate. With lag
   compensation (default) each output sample is stamped that much earlier, which keeps the smoothed
   motion aligned with the input (contacts and labels are computed on it); the clip's end is padded
   with its last value so the compensated output still covers the whole clip.
4. **Interpolate back** to the original frame times: monotone cubic (PCHIP, no overshoot) for joint
   angles and root position, slerp for the root orientation; frames outside the span of the
   filtered samples hold the nearest one.

Joint angles are clipped to the profile's limits afterwards and ``dof_vel_rad_s`` recomputed from them.

The root orientation is filtered in a continuous representation: each window's quaternions are
mapped to rotation vectors relative to a running reference (the window's own sample), averaged (or
component-wise median'd) there and mapped back with the exponential map. ``log(q_ref⁻¹ q)`` does not
depend on the sign of either quaternion, so there are no hemisphere flips, and ``exp`` always gives
a unit quaternion, so there is no renormalisation artefact.

The order of steps 2 and 3 differs from the paper's text on purpose (``median_first=True``): a
median of window m cannot remove a plateau at least ``(m + 1) / 2`` samples wide, and a moving
average of window w turns a one-sample spike into exactly such a plateau (w samples at 1/w height).
Despiking first removes the spike whole. ``median_first=False`` follows the paper's order.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import median_filter, uniform_filter1d

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.motion import RobotMotion, finite_difference

DOWNSAMPLE_METHODS = ("mean", "pick")


@dataclass
class SmoothConfig:
    """Parameters of :func:`smooth`. Windows are counted in samples of the *downsampled* signal.

    Attributes:
        downsample_factor: integer factor f ≥ 1 (1 = no downsampling). ``None``: derive it from
            ``target_fps`` as the integer nearest ``fps / target_fps`` (at least 1).
        target_fps: wished rate of the downsampled signal (Hz) when ``downsample_factor`` is None.
            Default 25 Hz: a 50 fps clip is halved, a 120 fps clip divided by 5 (24 Hz), a 30 fps
            clip kept. At 25 Hz the default windows keep a 0.5 Hz motion within about 1 % (tested: 2 %).
        downsample_method: ``"mean"`` (block average stamped at the block centre, anti-aliasing)
            or ``"pick"`` (every f-th frame, the literal reading).
        ma_window_samples: causal moving-average window w (samples at the downsampled rate; 1 = off).
        median_window_samples: median window m (odd; samples at the downsampled rate; 1 = off).
        median_first: despike before averaging (default, see module doc); False = the paper's order.
        lag_compensation: shift the moving average's output back by its delay (w - 1)/2 samples.
            False reproduces the paper literally (the output lags the input).
    """

    downsample_factor: int | None = None
    target_fps: float | None = 25.0
    downsample_method: str = "mean"
    ma_window_samples: int = 3
    median_window_samples: int = 3
    median_first: bool = True
    lag_compensation: bool = True

    def __post_init__(self) -> None:
        self.validate()  # a config that exists is a valid one: bad parameters fail before any work

    def to_dict(self) -> dict:
        return asdict(self)

    def validate(self) -> None:
        """Check the parameters that do not depend on a clip. Raises InputError."""
        f = self.downsample_factor
        if f is not None and (isinstance(f, bool) or not isinstance(f, (int, np.integer)) or f < 1):
            raise InputError(f"downsample factor must be an integer >= 1, got {f!r}")
        if f is None:
            if self.target_fps is None:
                raise InputError("give a downsample factor or a target rate")
            if not (
                isinstance(self.target_fps, (int, float)) and math.isfinite(self.target_fps) and self.target_fps > 0
            ):
                raise InputError(f"target rate must be a positive number of frames per second, got {self.target_fps!r}")
        if self.downsample_method not in DOWNSAMPLE_METHODS:
            raise InputError(f"downsample method must be one of {DOWNSAMPLE_METHODS}, got {self.downsample_method!r}")
        w, m = self.ma_window_samples, self.median_window_samples
        if not isinstance(w, (int, np.integer)) or isinstance(w, bool) or w < 1:
            raise InputError(f"moving-average window must be an integer >= 1 sample, got {w!r}")
        if not isinstance(m, (int, np.integer)) or isinstance(m, bool) or m < 1:
            raise InputError(f"median window must be an integer >= 1 sample, got {m!r}")
        if m % 2 == 0:
            raise InputError(f"median window must be odd (a centred median needs a middle sample), got {m}")

    def factor_for(self, fps: float) -> int:
        """The downsampling factor used for a clip at ``fps``."""
        if self.downsample_factor is not None:
            return int(self.downsample_factor)
        return max(1, int(round(fps / float(self.target_fps))))

    def check_clip(self, num_frames: int, fps: float, what: str | None = None) -> int:
        """Validate against a clip of ``num_frames`` at ``fps``; return the factor. Raises InputError."""
        self.validate()
        f = self.factor_for(fps)
        n = _num_samples(num_frames, f)
        rate = fps / f
        for name, win in (("moving-average", self.ma_window_samples), ("median", self.median_window_samples)):
            if win > n:
                raise InputError(
                    f"{name} window of {win} samples ({win / rate:.3g} s at {rate:.4g} Hz) is longer than the clip "
                    f"({num_frames} frames = {n} samples after downsampling by {f})",
                    what,
                )
        return f


# ----------------------------------------------------------------------------- steps


def _num_samples(num_frames: int, factor: int) -> int:
    """Samples after downsampling (both methods keep one per started block)."""
    return -(-num_frames // factor) if num_frames > 0 else 0


def _block_starts(num_frames: int, factor: int) -> tuple[np.ndarray, np.ndarray]:
    starts = np.arange(0, num_frames, factor)
    counts = np.minimum(factor, num_frames - starts)
    return starts, counts


def downsample(x: np.ndarray, factor: int, method: str = "mean") -> tuple[np.ndarray, np.ndarray]:
    """(T, D) signal → (n, D) samples and their times in frames of the original rate.

    ``"mean"`` averages each block of ``factor`` frames (the last block may be shorter) and stamps
    it at the mean frame index of the block; ``"pick"`` keeps frames 0, f, 2f, ...
    """
    T = len(x)
    starts, counts = _block_starts(T, factor)
    if method == "pick" or factor == 1:
        return np.array(x[starts], dtype=np.float64), starts.astype(np.float64)
    sums = np.add.reduceat(np.asarray(x, dtype=np.float64), starts, axis=0)
    return sums / counts[:, None], starts + (counts - 1) / 2.0


def downsample_quat(q_wxyz: np.ndarray, factor: int, method: str = "mean") -> tuple[np.ndarray, np.ndarray]:
    """Quaternion version of :func:`downsample`: the block mean is taken in the tangent space of the
    block's middle frame (rotation vectors relative to it), so it is sign-independent and unit-norm."""
    T = len(q_wxyz)
    starts, counts = _block_starts(T, factor)
    if method == "pick" or factor == 1:
        return np.array(q_wxyz[starts], dtype=np.float64), starts.astype(np.float64)
    ref = q_wxyz[starts + (counts - 1) // 2]
    block = np.repeat(np.arange(len(starts)), counts)
    rv = rot.quat_to_rotvec(rot.quat_mul(rot.quat_conj(ref[block]), q_wxyz))
    mean_rv = np.add.reduceat(rv, starts, axis=0) / counts[:, None]
    return rot.quat_mul(ref, rot.quat_from_rotvec(mean_rv)), starts + (counts - 1) / 2.0


def causal_moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """``y[i] = mean(x[i-w+1 .. i])`` along axis 0, the start padded with x[0] (delay (w-1)/2 samples)."""
    if window <= 1:
        return np.array(x, dtype=np.float64)
    # origin shifts scipy's centred window left so it ends at the current sample (causal).
    return uniform_filter1d(
        np.asarray(x, dtype=np.float64), size=window, axis=0, mode="nearest", origin=(window - 1) // 2
    )


def median(x: np.ndarray, window: int) -> np.ndarray:
    """Centred running median along axis 0 (per column), ends padded with the edge values."""
    if window <= 1:
        return np.array(x, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    size = (window,) + (1,) * (x.ndim - 1)
    return median_filter(x, size=size, mode="nearest")


def _window_indices(n: int, offsets: np.ndarray) -> np.ndarray:
    """(n, len(offsets)) indices i + offset, clamped to [0, n) (edge padding)."""
    return np.clip(np.arange(n)[:, None] + offsets[None, :], 0, n - 1)


def _tangent_reduce(q: np.ndarray, ref: np.ndarray, idx: np.ndarray, reducer) -> np.ndarray:
    """``ref · exp(reduce_k log(ref⁻¹ q[idx[:, k]]))``: a statistic of each window in the tangent space at ref."""
    n, k = idx.shape
    rel = rot.quat_mul(rot.quat_conj(ref)[:, None, :], q[idx])  # (n, k, 4)
    rv = rot.quat_to_rotvec(rel.reshape(-1, 4)).reshape(n, k, 3)
    return rot.quat_mul(ref, rot.quat_from_rotvec(reducer(rv, axis=1)))


def causal_moving_average_quat(q_wxyz: np.ndarray, window: int) -> np.ndarray:
    """Causal moving average of a (n, 4) quaternion track in rotation-vector space.

    The reference of each window is its newest sample; a second pass about the first estimate makes
    the result the window's rotation mean to well below float32 precision for windows spanning < 90°.
    """
    q = np.asarray(q_wxyz, dtype=np.float64)
    if window <= 1:
        return q.copy()
    idx = _window_indices(len(q), -np.arange(window))
    est = _tangent_reduce(q, q, idx, np.mean)
    return _tangent_reduce(q, est, idx, np.mean)


def median_quat(q_wxyz: np.ndarray, window: int) -> np.ndarray:
    """Centred running median of a quaternion track: component-wise median of the rotation vectors
    relative to the window's centre sample (a lone spike at the centre maps back onto its neighbours)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    if window <= 1:
        return q.copy()
    h = window // 2
    idx = _window_indices(len(q), np.arange(-h, h + 1))
    return _tangent_reduce(q, q, idx, np.median)


def interpolate_back(sample_frames: np.ndarray, y: np.ndarray, num_frames: int) -> np.ndarray:
    """PCHIP (monotone cubic, no overshoot) from samples at ``sample_frames`` to frames 0..T-1, ends held."""
    frames = np.clip(np.arange(num_frames, dtype=np.float64), sample_frames[0], sample_frames[-1])
    if len(sample_frames) == 1:
        return np.repeat(y[:1], num_frames, axis=0)
    return PchipInterpolator(sample_frames, y, axis=0, extrapolate=False)(frames)


def jitter(dof_pos_rad: np.ndarray) -> float:
    """Mean absolute second difference of joint angles over frames and joints (rad/frame²)."""
    q = np.asarray(dof_pos_rad, dtype=np.float64)
    if len(q) < 3:
        return 0.0
    return float(np.mean(np.abs(q[2:] - 2.0 * q[1:-1] + q[:-2])))


# ----------------------------------------------------------------------------- the stage


def _filter_track(x: np.ndarray, cfg: SmoothConfig, factor: int, lag_samples: float, pad: int, is_quat: bool):
    """One track through downsample → median/MA → (times in frames). Returns (sample_frames, values)."""
    if is_quat:
        xd, tf = downsample_quat(x, factor, cfg.downsample_method)
        med, ma = median_quat, causal_moving_average_quat
    else:
        xd, tf = downsample(x, factor, cfg.downsample_method)
        med, ma = median, causal_moving_average
    if cfg.median_first:
        xd = med(xd, cfg.median_window_samples)
    if pad:
        # Hold the last sample so the compensated output still reaches the clip's last frame.
        xd = np.concatenate([xd, np.repeat(xd[-1:], pad, axis=0)])
        tf = np.concatenate([tf, tf[-1] + factor * np.arange(1, pad + 1)])
    y = ma(xd, cfg.ma_window_samples)
    if not cfg.median_first:
        y = med(y, cfg.median_window_samples)
    return tf - lag_samples * factor, y


def _checked_root_quat(motion: RobotMotion, profile) -> np.ndarray:
    """The clip's root orientations, normalised and continuous (wxyz), after refusing a clip in another joint layout
    than ``profile`` or with non-finite values (:class:`InputError`)."""
    if list(motion.joint_names) != list(profile.joint_names):
        raise InputError(
            f"clip '{motion.clip_id}' has {len(motion.joint_names)} joints in another layout than profile "
            f"'{profile.name}'"
        )
    q_in = np.asarray(motion.root_quat_wxyz, dtype=np.float64)
    norms = np.linalg.norm(q_in, axis=1)
    if not np.all(np.isfinite(norms)) or np.any(norms < 1e-8):
        raise InputError(f"clip '{motion.clip_id}': root_quat_wxyz has zero-norm or non-finite quaternions")
    for name, arr in (("root_pos_m", motion.root_pos_m), ("dof_pos_rad", motion.dof_pos_rad)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"clip '{motion.clip_id}': {name} has non-finite values")
    q_in = rot.quat_continuous(q_in / norms[:, None])

    return q_in


def _report(
    motion: RobotMotion,
    cfg: SmoothConfig,
    factor: int,
    lag_samples: float,
    dof: np.ndarray,
    dof_raw: np.ndarray,
    root_pos: np.ndarray,
    rot_dev: np.ndarray,
) -> dict:
    """The smoothing report of one clip (keys listed in :func:`smooth`)."""
    T = motion.num_frames
    j_before, j_after = jitter(motion.dof_pos_rad), jitter(dof)
    return {
        "clip_id": motion.clip_id,
        "frames": T,
        "fps": float(motion.fps),
        "downsample_factor": factor,
        "downsampled_fps": float(motion.fps / factor),
        "ma_window_samples": int(cfg.ma_window_samples),
        "median_window_samples": int(cfg.median_window_samples),
        "lag_frames": float(lag_samples * factor),
        "lag_s": float(lag_samples * factor / motion.fps),
        "lag_compensated": bool(cfg.lag_compensation),
        "residual_lag_frames": 0.0 if cfg.lag_compensation else float(lag_samples * factor),
        "jitter_before_rad_per_frame2": j_before,
        "jitter_after_rad_per_frame2": j_after,
        "jitter_ratio": float(j_before / j_after) if j_after > 0 else None,
        "max_dev_joint_rad": float(np.max(np.abs(dof - motion.dof_pos_rad))) if T else 0.0,
        "max_dev_root_pos_m": float(np.max(np.linalg.norm(root_pos - motion.root_pos_m, axis=1))) if T else 0.0,
        "max_dev_root_rot_rad": float(np.max(rot_dev)) if T else 0.0,
        "clipped_values": int(np.count_nonzero(dof != dof_raw)),
    }


def smooth(motion: RobotMotion, profile, config: SmoothConfig | None = None) -> tuple[RobotMotion, dict]:
    """Smooth one clip; return the smoothed motion and a report. Pure: nothing is read or written.

    Joint angles (per joint) and the root position (per world axis) go through the same scalar
    pipeline; the root orientation through its rotation-vector counterpart with slerp at the end.
    Joint angles are then clipped to ``profile.joint_limits_rad`` and velocities recomputed.

    Report keys (units in the names): ``downsample_factor``, ``downsampled_fps``, ``lag_frames`` /
    ``lag_s`` (delay of the causal moving average), ``lag_compensated``, ``residual_lag_frames``,
    ``jitter_before_rad_per_frame2``, ``jitter_after_rad_per_frame2``, ``jitter_ratio``,
    ``max_dev_joint_rad``, ``max_dev_root_pos_m``, ``max_dev_root_rot_rad``, ``clipped_values``.

    The returned motion's metadata is derived from the input's (``dataset.derive_metadata``): stage
    ``smooth`` appended to ``stage_history``, ``params`` = ``config.to_dict()``, the report under
    the key ``smooth``. Raises InputError for bad parameters or a clip too short for the windows.
    """
    cfg = config or SmoothConfig()
    T = motion.num_frames
    factor = cfg.check_clip(T, motion.fps, motion.clip_id and f"clip '{motion.clip_id}'")
    q_in = _checked_root_quat(motion, profile)

    lag_samples = (cfg.ma_window_samples - 1) / 2.0
    pad = int(math.ceil(lag_samples)) if cfg.lag_compensation else 0
    shift = lag_samples if cfg.lag_compensation else 0.0

    frames = np.arange(T, dtype=np.float64)
    lin = np.concatenate([motion.dof_pos_rad, motion.root_pos_m], axis=1)
    tf, y = _filter_track(lin, cfg, factor, shift, pad, is_quat=False)
    lin_out = interpolate_back(tf, y, T)
    tq, yq = _filter_track(q_in, cfg, factor, shift, pad, is_quat=True)
    quat_out = rot.slerp_wxyz(tq, yq, frames)  # clamps to the samples' span (ends held)

    K = motion.dof_pos_rad.shape[1]
    limits = profile.joint_limits_rad
    dof_raw = lin_out[:, :K]
    dof = np.clip(dof_raw, limits[:, 0], limits[:, 1])
    root_pos = lin_out[:, K:]

    quat_out = rot.quat_continuous(rot.quat_normalize(quat_out))
    if np.dot(quat_out[0], q_in[0]) < 0:  # keep the input's sign convention at the first frame
        quat_out = -quat_out
    rel = rot.quat_mul(rot.quat_conj(q_in), quat_out)
    rot_dev = 2.0 * np.arctan2(np.linalg.norm(rel[:, 1:], axis=1), np.abs(rel[:, 0]))

    report = _report(motion, cfg, factor, lag_samples, dof, dof_raw, root_pos, rot_dev)
    # New metadata (the input's is not touched): the stage and its parameters appended to the history.
    metadata = wds.derive_metadata(motion.full_metadata(), "robot_motion", "smooth", cfg.to_dict(), smooth=report)
    out = motion.replace(
        root_pos_m=root_pos,
        root_quat_wxyz=quat_out,
        dof_pos_rad=dof,
        dof_vel_rad_s=finite_difference(dof, motion.fps),
        metadata=metadata,
    )
    return out, report


__all__ = [
    "SmoothConfig",
    "smooth",
    "downsample",
    "downsample_quat",
    "causal_moving_average",
    "causal_moving_average_quat",
    "median",
    "median_quat",
    "interpolate_back",
    "jitter",
]
