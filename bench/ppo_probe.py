"""Probe of stage-1 PPO's step size: the KL and learning rate of every update, and the observation normaliser.

    python bench/ppo_probe.py LABELS --out RUN [--clip demo_sit_025cm] [--iterations 120]
        [--num-envs 64] [--seed 0] [--schedule adaptive|fixed] [--lr 1e-3] [--init-std 0.5] [--desired-kl 0.01]
        [--epochs 5] [--mini-batches 4] [--kl-stop 1.5] [--fade time|performance]

Trains like ``wmtrain ppo LABELS --clip ID --aids --residual --gains asap`` (same environment and learning aids)
with the PPO settings given (``--fade`` picks the assistance schedule, ``AssistConfig.fade``), and records,
per iteration:

- ``kl_update``: KL(rollout policy ‖ updated policy) on the rollout's observations, measured for any schedule
  (rsl_rl computes a KL only under the adaptive one);
- ``kl_mean`` / ``kl_last``: rsl_rl's KL(old ‖ new) of the Gaussian policy, averaged over the update's
  mini-batches and of its last mini-batch (the whole update's move away from the rollout policy);
- ``kl_first`` / ``kl_second``: the KL before any gradient step (0 unless the policy's output moved between
  the rollout and the update for another reason) and after one;
- ``lr``: the learning rate after the update (the adaptive schedule divides it by 1.5 on every mini-batch whose
  KL exceeds 2 × desired_kl, and multiplies by 1.5 below desired_kl / 2, floor 1e-5);
- the actor's empirical normaliser as the update saw it: how many inputs have variance < 1e-4 and the largest
  normalised input |(x − mean) / (std + eps)| over the rollout.

Prints a table every 10 iterations and the run's evaluated survival (``summary.json``, deterministic policy,
no assistance, from the clip's first frame); writes RUN/probe.json with every series.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

VAR_SMALL = 1e-4  # "near-constant" input: variance below this (std < 0.01, the normaliser's own eps)


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("labels", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--clip", default="demo_sit_025cm")
    p.add_argument("--iterations", type=int, default=120)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--schedule", choices=("adaptive", "fixed"), default=None)
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--init-std", type=float, default=None)
    p.add_argument("--desired-kl", type=float, default=None)
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--mini-batches", type=int, default=None)
    p.add_argument("--kl-stop", type=float, default=None, help="PPOConfig.kl_stop (0: every epoch whatever the KL)")
    p.add_argument("--fade", choices=("time", "performance"), default="time",
                   help="assistance schedule: fade by training progress or by episode success")
    p.add_argument("--assist-set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an AssistConfig field, e.g. success_up=0.95 (repeatable)")
    return p.parse_args(argv)


def _ppo_cfg(args):
    from wmtrain.rl.config import PPOConfig

    over = {"schedule": args.schedule, "learning_rate": args.lr, "init_std": args.init_std,
            "desired_kl": args.desired_kl, "num_learning_epochs": args.epochs, "num_mini_batches": args.mini_batches,
            "kl_stop": args.kl_stop}
    return PPOConfig(save_interval=max(args.iterations, 1), **{k: v for k, v in over.items() if v is not None})


def _assist_cfg(cfg, fade: str, settings: list[str]):
    """``cfg`` with ``fade`` and the ``KEY=VALUE`` overrides, each value parsed as its field's default's type."""
    over = {"fade": fade}
    for item in settings:
        key, _, value = item.partition("=")
        old = getattr(cfg, key)
        over[key] = value.lower() in ("1", "true", "yes") if isinstance(old, bool) else type(old)(value)
    return dataclasses.replace(cfg, **over)


class Recorder:
    """Wraps rsl_rl's ``MLPModel.get_kl_divergence`` and ``PPO.update`` (class attributes, restored by
    :meth:`close`) to record the KL of each mini-batch and the normaliser seen by each update."""

    def __init__(self) -> None:
        from rsl_rl.algorithms import PPO
        from rsl_rl.models import MLPModel

        self._cls = (MLPModel, PPO)
        self._orig = (MLPModel.get_kl_divergence, PPO.update)
        self.rows: list[dict] = []
        self._kls: list[float] = []
        rec = self

        def kl(model, old, new):
            out = rec._orig[0](model, old, new)
            rec._kls.append(float(out.mean()))
            return out

        def update(alg):
            stats = rec._normaliser(alg)
            lr0 = float(alg.learning_rate)
            obs, before = rec._policy(alg)
            result = rec._orig[1](alg)
            kl_update = rec._kl_since(alg, obs, before)
            kls = np.array(rec._kls[1:] or [0.0])  # the first mini-batch compares a policy with itself
            rec.rows.append({"lr_before": lr0, "lr": float(alg.learning_rate), "kl_update": kl_update,
                             "kl_first": rec._kls[0] if rec._kls else 0.0,
                             "kl_second": rec._kls[1] if len(rec._kls) > 1 else 0.0, "kl_mean": float(kls.mean()),
                             "kl_last": float(kls[-1]), "kl_max": float(kls.max()),
                             "policy_std": float(alg.actor.output_std.mean()), **stats})
            rec._kls = []
            return result

        MLPModel.get_kl_divergence = kl
        PPO.update = update

    @staticmethod
    def _policy(alg):
        """The rollout's observations, the actor's distribution on them and its normaliser statistics."""
        import torch

        obs = alg.storage.observations.flatten(0, 1)
        norm = alg.actor.obs_normalizer
        with torch.no_grad():
            alg.actor(obs, stochastic_output=True)
            params = tuple(p.clone() for p in alg.actor.output_distribution_params)
        stats = {k: v.clone() for k, v in norm.state_dict().items()} if hasattr(norm, "_var") else None
        return obs, (params, stats)

    def _kl_since(self, alg, obs, before) -> float:
        """KL(rollout policy ‖ updated policy) on the rollout's observations with the rollout's normaliser
        statistics (rsl_rl refits the normaliser at the end of the update; that move is not the gradient's)."""
        import torch

        params, stats = before
        norm = alg.actor.obs_normalizer
        fitted = {k: v.clone() for k, v in norm.state_dict().items()} if stats is not None else None
        with torch.no_grad():
            if stats is not None:
                norm.load_state_dict(stats)
            alg.actor(obs, stochastic_output=True)
            kl = self._orig[0](alg.actor, params, alg.actor.output_distribution_params)
            if fitted is not None:
                norm.load_state_dict(fitted)
        return float(kl.mean())

    @staticmethod
    def _normaliser(alg) -> dict:
        import torch

        norm = alg.actor.obs_normalizer
        if not isinstance(norm, torch.nn.Module) or not hasattr(norm, "_var"):
            return {}
        obs = torch.cat([alg.storage.observations[g].flatten(0, 1) for g in alg.actor.obs_groups], dim=1)
        z = ((obs - norm._mean) / (norm._std + norm.eps)).abs()
        var = norm._var.flatten()
        return {"n_inputs": int(var.numel()), "n_var_small": int((var < VAR_SMALL).sum()),
                "var_min": float(var.min()), "var_median": float(var.median()), "z_max": float(z.max()),
                "z_p999": float(torch.quantile(z.flatten()[:: max(1, z.numel() // 500_000)], 0.999))}

    def close(self) -> None:
        self._cls[0].get_kl_divergence, self._cls[1].update = self._orig


COLUMNS = (("lr", "9.2e"), ("kl_first", "9.2e"), ("kl_second", "9.4f"), ("kl_mean", "9.4f"), ("kl_update", "9.4f"),
           ("policy_std", "6.3f"), ("n_var_small", "8d"), ("z_max", "8.1f"))


def _print_table(rows: list[dict]) -> None:
    """Every 10th iteration and the last: the columns of ``COLUMNS``."""
    widths = [max(len(name), int(fmt.split(".")[0].rstrip("d"))) for name, fmt in COLUMNS]
    print("  it " + " ".join(f"{name:>{w}}" for (name, _), w in zip(COLUMNS, widths, strict=True)))
    for i, r in enumerate(rows):
        if i % 10 == 0 or i == len(rows) - 1:
            cells = (f"{format(r.get(n, -1), fmt):>{w}}" for (n, fmt), w in zip(COLUMNS, widths, strict=True))
            print(f"{i:4d} " + " ".join(cells))


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    from wmtrain.env.config import EnvConfig
    from wmtrain.ppo import train

    env_cfg = EnvConfig(gains="asap", residual_actions=True).with_training_aids(args.iterations * 24, assist=True)
    env_cfg = dataclasses.replace(env_cfg, assist=_assist_cfg(env_cfg.assist, args.fade, args.assist_set))
    ppo_cfg = _ppo_cfg(args)
    rec = Recorder()
    t0 = time.perf_counter()
    try:
        res = train(args.labels, args.clip, args.out, num_envs=args.num_envs, iterations=args.iterations,
                    seed=args.seed, env_cfg=env_cfg, ppo_cfg=ppo_cfg)
    finally:
        rec.close()
    wall = time.perf_counter() - t0
    _print_table(rec.rows)
    kl_upd = np.array([r["kl_update"] for r in rec.rows])
    lr = np.array([r["lr"] for r in rec.rows])
    out = {"args": {k: str(v) for k, v in vars(args).items()}, "ppo": vars(ppo_cfg) | {}, "wall_s": wall,
           "initial": res.initial, "final": res.final, "rows": rec.rows,
           "kl_update_median": float(np.median(kl_upd)), "lr_median": float(np.median(lr)),
           "iterations_at_lr_floor": int((lr <= 1.0001e-5).sum())}
    (args.out / "probe.json").write_text(json.dumps(out, indent=1, default=str))
    print(f"evaluated mean length {res.initial['mean_length_steps']:.1f} -> {res.final['mean_length_steps']:.1f} "
          f"steps; median KL per update {out['kl_update_median']:.4f}; median lr {out['lr_median']:.2e}; "
          f"{out['iterations_at_lr_floor']}/{len(lr)} iterations at the 1e-5 floor; wall {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
