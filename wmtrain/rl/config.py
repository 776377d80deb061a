"""PPO settings (``PPOConfig``) and the ``train_cfg`` dict rsl_rl's ``OnPolicyRunner`` takes."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from wmlabel.configio import config_from_dict
from wmlabel.errors import InputError


@dataclass
class PPOConfig:
    """rsl_rl runner settings; defaults from BeyondMimic/mjlab (README §7) unless noted."""

    num_steps_per_env: int = 24
    save_interval: int = 50
    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = True  # absolute angles and heights of different scales → empirical normalisation
    init_std: float = 0.2  # BeyondMimic: 1.0; see docs/env.md "PPO" for why smaller on CPU budgets
    # ρ of the exploration noise's AR(1) process (rsl_adapter.CorrelatedGaussian; 0 = rsl_rl's white noise):
    # 0.9 keeps a perturbation for ≈ 10 control steps (0.2 s), docs/env.md "PPO".
    noise_correlation: float = 0.9
    learning_rate: float = 3e-5  # BeyondMimic: 1e-3; docs/results.md "PPO step size" for why smaller here
    schedule: str = "adaptive"
    desired_kl: float = 0.02  # rsl_rl: 0.01; docs/results.md "A larger trust region" for the measurement
    # An update ends once its KL from the rollout's policy exceeds kl_stop × desired_kl (rsl_adapter.KLStopPPO;
    # 0 = rsl_rl's update, every epoch whatever the KL): docs/results.md "Keeping what is learned".
    kl_stop: float = 1.5
    # The critic's own fixed learning rate, trained on every mini-batch even after the actor's KL stop
    # (rsl_adapter.KLStopPPO); 0 = rsl_rl's shared rate, the actor's.
    critic_learning_rate: float = 1e-3
    # rsl_rl's clipped value loss (each value kept within clip_param of the rollout's per update); False: plain
    # squared error (Spinning Up's value loss).
    clip_value_loss: bool = True
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    # torch CPU threads of the PPO update; 0 = one or every core, whichever is faster on this machine now (timed
    # every 50 updates: rl/update_threads.py). Collection keeps the caller's setting (docs/env.md "PPO").
    update_threads: int = 0
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.005
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0

    def __post_init__(self) -> None:
        self.actor_hidden_dims = tuple(int(h) for h in self.actor_hidden_dims)
        self.critic_hidden_dims = tuple(int(h) for h in self.critic_hidden_dims)
        problems = [
            f"{f.name} must be a positive integer"
            for f in fields(self)
            if f.type == "int" and f.name != "update_threads"
            and (isinstance(getattr(self, f.name), bool) or getattr(self, f.name) < 1)
        ]
        if isinstance(self.update_threads, bool) or not isinstance(self.update_threads, int) or self.update_threads < 0:
            problems.append("update_threads must be an integer >= 0 (0 = chosen by the clock)")
        problems += [
            f"{f.name} must be a finite number >= 0"
            for f in fields(self)
            if f.type == "float"
            and not (
                isinstance(getattr(self, f.name), (int, float))
                and math.isfinite(getattr(self, f.name))
                and getattr(self, f.name) >= 0
            )
        ]
        if not self.noise_correlation < 1.0:
            problems.append("noise_correlation must be below 1")
        if min(self.actor_hidden_dims + self.critic_hidden_dims, default=0) < 1:
            problems.append("hidden dims must be positive")
        if problems:
            raise InputError("invalid PPO config: " + "; ".join(problems))

    @classmethod
    def from_dict(cls, data: dict, path: str | Path | None = None) -> PPOConfig:
        """From a run.json ``ppo`` table; unknown keys are an error naming ``path`` and the key (a typo must not
        train with a default)."""
        return config_from_dict(cls, data, path=path, where="PPO config")


def runner_config(cfg: PPOConfig, extra_groups: tuple[str, ...] = ()) -> dict:
    """The ``train_cfg`` dict of rsl-rl-lib 6.x's ``OnPolicyRunner``.

    Observation groups: the actor reads ``actor`` (+ ``wm`` in stage 2), the critic ``actor`` +
    ``privileged`` (root linear velocity, friction, push force) — the paper's asymmetric PPO."""
    from .rsl_adapter import KL_STOP_PPO

    extra = list(extra_groups)
    return {
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "logger": "tensorboard",
        "check_for_nan": True,
        "obs_groups": {"actor": ["actor"] + extra, "critic": ["actor", "privileged"] + extra},
        "algorithm": {
            "class_name": KL_STOP_PPO,
            "kl_stop": cfg.kl_stop,
            "critic_learning_rate": cfg.critic_learning_rate,
            "update_threads": cfg.update_threads,
            "num_learning_epochs": cfg.num_learning_epochs,
            "num_mini_batches": cfg.num_mini_batches,
            "clip_param": cfg.clip_param,
            "gamma": cfg.gamma,
            "lam": cfg.lam,
            "value_loss_coef": cfg.value_loss_coef,
            "entropy_coef": cfg.entropy_coef,
            "learning_rate": cfg.learning_rate,
            "max_grad_norm": cfg.max_grad_norm,
            "use_clipped_value_loss": cfg.clip_value_loss,
            "schedule": cfg.schedule,
            "desired_kl": cfg.desired_kl,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.actor_hidden_dims),
            "activation": cfg.activation,
            "obs_normalization": cfg.obs_normalization,
            "distribution_cfg": _distribution_cfg(cfg),
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": cfg.activation,
            "obs_normalization": cfg.obs_normalization,
        },
    }


def _distribution_cfg(cfg: PPOConfig) -> dict:
    """The actor's output distribution: rsl_rl's Gaussian, with temporally correlated noise when ρ > 0."""
    out = {"class_name": "GaussianDistribution", "init_std": cfg.init_std, "std_type": "scalar"}
    if cfg.noise_correlation > 0.0:
        from .rsl_adapter import CORRELATED_GAUSSIAN

        out |= {"class_name": CORRELATED_GAUSSIAN, "noise_correlation": cfg.noise_correlation}
    return out
