"""Domain randomisation (the paper's table "Domain Randomization Parameters") and random pushes.

Parameters are drawn per environment at every reset, uniformly in the configured ranges:
link mass ×[0.8, 1.2] (each body independently; inertia scales with it), CoM offset [−0.1, 0.1] m
per axis on ``com_offset_bodies``, ground friction [0.5, 1.5], motor strength ×[0.8, 1.2], Kp and
Kd ×[0.75, 1.25] (each joint independently), action delay [5, 25] ms rounded to whole physics steps.
With randomisation disabled every factor is 1, offsets 0, friction the scene's, delay 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import PushConfig, RandomizationConfig


@dataclass
class DomainParams:
    """Per-environment physical parameters, arrays over N environments."""

    mass_scale: np.ndarray  # (N, nbody) (world body included, always 1)
    com_offset_m: np.ndarray  # (N, len(com_bodies), 3)
    friction: np.ndarray  # (N,)
    motor_strength: np.ndarray  # (N, K)
    kp_scale: np.ndarray  # (N, K)
    kd_scale: np.ndarray  # (N, K)
    delay_steps: np.ndarray  # (N,) int, physics steps of action delay
    delay_ms: np.ndarray  # (N,) the drawn delay before rounding


def delay_ms_to_steps(delay_ms: np.ndarray, sim_dt_s: float) -> np.ndarray:
    """Delay in whole physics steps (rounded to the nearest step)."""
    return np.rint(np.asarray(delay_ms) / (sim_dt_s * 1000.0)).astype(np.int64)


def sample_domain(
    cfg: RandomizationConfig,
    rng: np.random.Generator,
    n: int,
    nbody: int,
    num_dof: int,
    num_com_bodies: int,
    sim_dt_s: float,
    nominal_friction: float = 1.0,
) -> DomainParams:
    """Draw ``n`` environments' parameters."""
    if not cfg.enabled:
        return DomainParams(
            mass_scale=np.ones((n, nbody)),
            com_offset_m=np.zeros((n, num_com_bodies, 3)),
            friction=np.full(n, nominal_friction),
            motor_strength=np.ones((n, num_dof)),
            kp_scale=np.ones((n, num_dof)),
            kd_scale=np.ones((n, num_dof)),
            delay_steps=np.zeros(n, dtype=np.int64),
            delay_ms=np.zeros(n),
        )
    u = lambda rng_range, shape: rng.uniform(rng_range[0], rng_range[1], size=shape)  # noqa: E731
    mass = u(cfg.link_mass_scale, (n, nbody))
    mass[:, 0] = 1.0  # the world body has no mass to scale
    delay_ms = u(cfg.action_delay_ms, n)
    return DomainParams(
        mass_scale=mass,
        com_offset_m=u(cfg.com_offset_m, (n, num_com_bodies, 3)),
        friction=u(cfg.friction, n),
        motor_strength=u(cfg.motor_strength_scale, (n, num_dof)),
        kp_scale=u(cfg.kp_scale, (n, num_dof)),
        kd_scale=u(cfg.kd_scale, (n, num_dof)),
        delay_steps=delay_ms_to_steps(delay_ms, sim_dt_s),
        delay_ms=delay_ms,
    )


def delayed_action_index(delay_steps: np.ndarray, decimation: int) -> np.ndarray:
    """(N, decimation) how many control steps back the action applied at each physics sub-step was issued.

    Action a_t is issued at physics step s = decimation·t and reaches the motors ``delay_steps`` later, so
    at sub-step k of control step t the motors hold a_j with j = t + floor((k − delay) / decimation):
    0 = the current action, 1 = the previous one, ...
    """
    k = np.arange(decimation)[None, :]
    return -np.floor_divide(k - np.asarray(delay_steps)[:, None], decimation)


class PushState:
    """Random horizontal pushes on one body, per environment, as a force (N) held for a duration."""

    def __init__(self, cfg: PushConfig, n: int, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.force_n = np.zeros((n, 3))
        self.time_left_s = np.zeros(n)
        self.next_push_s = self._interval(n)

    def _interval(self, n: int) -> np.ndarray:
        return self.rng.uniform(*self.cfg.interval_s, size=n)

    def reset(self, ids: np.ndarray) -> None:
        self.force_n[ids] = 0.0
        self.time_left_s[ids] = 0.0
        self.next_push_s[ids] = self._interval(len(ids))

    def advance(self, dt_s: float) -> np.ndarray:
        """Move time on by ``dt_s``; returns the (N, 3) world force to apply during the next step."""
        if not self.cfg.enabled:
            return self.force_n
        active = self.time_left_s > 0
        self.time_left_s[active] -= dt_s
        ended = active & (self.time_left_s <= 0)
        self.force_n[ended] = 0.0
        self.next_push_s[ended] = self._interval(int(ended.sum()))
        waiting = ~active
        self.next_push_s[waiting] -= dt_s
        start = waiting & (self.next_push_s <= 0)
        if start.any():
            m = int(start.sum())
            mag = self.rng.uniform(*self.cfg.force_n, size=m)
            ang = self.rng.uniform(-np.pi, np.pi, size=m)
            self.force_n[start] = np.stack([mag * np.cos(ang), mag * np.sin(ang), np.zeros(m)], axis=1)
            self.time_left_s[start] = self.rng.uniform(*self.cfg.duration_s, size=m)
        return self.force_n
