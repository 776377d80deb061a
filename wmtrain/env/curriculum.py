"""Training curricula as functions of progress p ∈ [0, 1]: assistance, push and randomisation strength,
termination thresholds. The environment evaluates them each step from its own step count."""

from __future__ import annotations

import dataclasses

import numpy as np

from wmlabel import rotations as rot

from .config import AssistConfig, CurriculumConfig, PushConfig, RandomizationConfig, TerminationConfig


def progress(cfg: CurriculumConfig, steps_done: int) -> float:
    """p = min(1, steps_done / cfg.steps); 1 when there is no curriculum (``steps`` 0)."""
    return 1.0 if cfg.steps <= 0 else min(1.0, steps_done / cfg.steps)


def ramp(p: float, start: float, end_progress: float, start_progress: float = 0.0) -> float:
    """``start`` until ``start_progress``, then linear to 1 at ``end_progress``, 1 after."""
    return start + (1.0 - start) * min(1.0, max(0.0, p - start_progress) / (end_progress - start_progress))


def assist_scale(cfg: AssistConfig, p: float) -> float:
    """s(p) of the time fade: 1 until ``hold_progress``, linear to 0 at ``fade_end_progress``, 0 after (and when
    disabled)."""
    if not cfg.enabled or p >= cfg.fade_end_progress:
        return 0.0
    if p <= cfg.hold_progress:
        return 1.0
    return 1.0 - (p - cfg.hold_progress) / (cfg.fade_end_progress - cfg.hold_progress)


class PerformanceFade:
    """The assistance scale of ``AssistConfig.fade == "performance"``: starts at 1 and moves by the success of
    finished training episodes, one decision per ``window_episodes`` of them (see :class:`AssistConfig`)."""

    def __init__(self, cfg: AssistConfig):
        self.cfg = cfg
        self.scale = 1.0
        self.last_success_frac = float("nan")
        self._n = 0
        self._ok = 0

    def record(self, length_steps: np.ndarray, reached_end: np.ndarray) -> None:
        """Count finished episodes: ``length_steps`` control steps each, ``reached_end`` true where the episode
        ran to its clip's end (a time-out, not a fall)."""
        c = self.cfg
        ok = np.asarray(length_steps) >= c.success_steps
        if c.time_out_success:
            ok |= np.asarray(reached_end, dtype=bool)
        self._n += ok.size
        self._ok += int(ok.sum())
        if self._n < c.window_episodes:
            return
        self.last_success_frac = self._ok / self._n
        if self.last_success_frac >= c.success_up:
            self.scale = max(0.0, self.scale - c.fade_step)
        elif self.last_success_frac < c.success_down:
            self.scale = min(1.0, self.scale + c.rise_step)
        self._n = self._ok = 0


def assist_wrench(
    cfg: AssistConfig, scale: float, pos_m, ref_pos_m, vel_m_s, quat_wxyz, ref_quat_wxyz, ang_vel_world_rad_s
) -> np.ndarray:
    """(N, 6) world force (N) and torque (N m) on the root: s·PD toward the reference root pose (Yu et al. 2018)."""
    n = len(pos_m)
    if scale <= 0.0:
        return np.zeros((n, 6))
    f = cfg.kp_n_m * (ref_pos_m - pos_m) - cfg.kd_n_s_m * vel_m_s
    err = rot.quat_to_rotvec(rot.quat_mul(ref_quat_wxyz, rot.quat_conj(quat_wxyz)))  # world-frame rotation q → q̂
    t = cfg.kp_rot_nm_rad * err - cfg.kd_rot_nm_s_rad * ang_vel_world_rad_s
    f = _clip_norm(f, cfg.max_force_n)
    t = _clip_norm(t, cfg.max_torque_nm)
    return scale * np.concatenate([f, t], axis=1)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v * np.minimum(1.0, limit / np.maximum(n, 1e-12))


def scaled_pushes(cfg: PushConfig, cur: CurriculumConfig, p: float) -> PushConfig:
    """Pushes with the force range's upper end scaled by the curriculum."""
    s = ramp(p, cur.push_start_scale, cur.ramp_end_progress, cur.ramp_start_progress)
    return dataclasses.replace(cfg, force_n=(cfg.force_n[0] * s, cfg.force_n[1] * s))


def scaled_randomization(cfg: RandomizationConfig, cur: CurriculumConfig, p: float) -> RandomizationConfig:
    """Randomisation ranges shrunk toward their nominal value (1 for scales, 0 for offsets and the smallest
    delay) by the curriculum; friction shrinks toward the middle of its range."""
    s = ramp(p, cur.randomization_start_scale, cur.ramp_end_progress, cur.ramp_start_progress)
    if s >= 1.0:
        return cfg

    def around(r, c):
        return (c + s * (r[0] - c), c + s * (r[1] - c))

    return dataclasses.replace(
        cfg,
        link_mass_scale=around(cfg.link_mass_scale, 1.0),
        com_offset_m=around(cfg.com_offset_m, 0.0),
        friction=around(cfg.friction, 0.5 * sum(cfg.friction)),
        motor_strength_scale=around(cfg.motor_strength_scale, 1.0),
        kp_scale=around(cfg.kp_scale, 1.0),
        kd_scale=around(cfg.kd_scale, 1.0),
        action_delay_ms=around(cfg.action_delay_ms, cfg.action_delay_ms[0]),
    )


def termination_thresholds(cfg: TerminationConfig, p: float) -> tuple[float, float]:
    """(root height error m, tilt error rad) at progress p: from the ``*_start`` values to the final ones."""

    def interp(start, final):
        if start is None:
            return final
        return start + (final - start) * min(1.0, p / max(cfg.loosen_end_progress, 1e-9))

    return interp(cfg.root_height_error_start_m, cfg.root_height_error_m), interp(
        cfg.tilt_error_start_rad, cfg.tilt_error_rad
    )
