"""Where a stage-1 PPO iteration's wall time goes: collection (env steps + actor inference) against the update.

    python bench/ppo_speed.py LABELS [--clip demo_sit_025cm] [--num-envs 256] [--iterations 3]
        [--variant NAME:key=value,key=value ...] [--rounds 2]

Every variant trains on one shared environment (the ``wmtrain ppo`` defaults for ``--clip``) with its own fresh
runner; a variant is a name and ``PPOConfig`` fields (``actor_hidden_dims=256-128``, ``num_learning_epochs=3``,
...) plus ``threads=N`` (torch intra-op threads during the update) and ``matmul=high|medium``
(``torch.set_float32_matmul_precision``). Variants are timed in ``--rounds`` interleaved rounds so that a loaded
machine slows all of them alike; the figures are the medians over rounds of the per-iteration means. Prints, per
variant: seconds per iteration, of which collection and update, env steps/s over the whole iteration and over the
collection alone, and the update's share of the iteration. ``baseline`` (the shipped ``PPOConfig``) is always
measured first.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("labels", type=Path)
    p.add_argument("--clip", default="demo_sit_025cm")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--iterations", type=int, default=3, help="timed iterations per variant and round")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--variant", action="append", default=[], help="NAME:key=value,key=value")
    p.add_argument("--old-defaults", action="store_true",
                   help="baseline = the earlier PPO update (kl_stop 0: every epoch whatever the KL)")
    return p.parse_args(argv)


OLD = {"kl_stop": 0.0}


DEFAULT_THREADS = 1


def _value(key: str, text: str):
    from wmtrain.rl.config import PPOConfig

    if key.endswith("_dims"):
        return tuple(int(x) for x in text.split("-"))
    default = getattr(PPOConfig(), key, None)
    if isinstance(default, bool):
        return text.lower() in ("1", "true", "yes")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
    return text


def parse_variant(spec: str) -> tuple[str, dict, dict]:
    """(name, PPOConfig fields, run settings {threads, matmul})."""
    name, _, rest = spec.partition(":")
    ppo, run = {}, {}
    for kv in filter(None, rest.split(",")):
        k, _, v = kv.partition("=")
        if k in ("threads", "matmul"):
            run[k] = int(v) if k == "threads" else v
        else:
            ppo[k] = _value(k, v)
    return name, ppo, run


class _Timer:
    """Wraps the env's ``step`` and the algorithm's ``update`` to add up their wall time."""

    def __init__(self, env, alg):
        self.collect = self.update = self.update_cpu = 0.0
        self._step, self._update = env.step, alg.update
        env.step = self._timed_step
        alg.update = self._timed_update

    def _timed_step(self, a):
        t = time.perf_counter()
        out = self._step(a)
        self.collect += time.perf_counter() - t
        return out

    def _timed_update(self):
        t, c = time.perf_counter(), time.process_time()
        out = self._update()
        self.update += time.perf_counter() - t
        self.update_cpu += time.process_time() - c
        return out


def time_variant(env, ppo_fields: dict, run: dict, iterations: int) -> dict:
    from wmtrain.rl.config import PPOConfig
    from wmtrain.runs import make_runner

    fields = {k: v for k, v in ppo_fields.items() if k != "torch_threads"}
    threads = run.get("threads", ppo_fields.get("torch_threads", DEFAULT_THREADS))
    cfg = PPOConfig(**{**fields, "save_interval": 10**6})
    torch.set_num_threads(threads)
    torch.set_float32_matmul_precision(run.get("matmul", "highest"))
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(env, cfg, None, "cpu", quiet=True)
        runner.learn(1)  # warm-up: first-touch allocations, the normaliser's first fit
    step0 = env.step
    timer = _Timer(env, runner.alg)
    t, c = time.perf_counter(), time.process_time()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            runner.learn(iterations)
    finally:
        env.step = step0
    wall = (time.perf_counter() - t) / iterations
    cpu = (time.process_time() - c) / iterations
    update = timer.update / iterations
    collect = wall - update  # env steps, actor inference, storage, returns, logging
    steps = env.num_envs * cfg.num_steps_per_env
    return {"iteration_s": wall, "collection_s": collect, "update_s": update, "env_step_s": timer.collect / iterations,
            "steps_per_s": steps / wall, "collection_steps_per_s": steps / collect, "update_share": update / wall,
            "collection_cpu_s": cpu - timer.update_cpu / iterations, "update_cpu_s": timer.update_cpu / iterations}


def main(argv=None) -> int:
    a = _parse(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    from wmtrain.env.config import EnvConfig
    from wmtrain.runs import make_env

    cfg = EnvConfig(residual_actions=True).with_training_aids(100 * 24)
    env = make_env(a.labels, a.clip, cfg, a.num_envs, "cpu", 0)
    variants = [("baseline", dict(OLD) if a.old_defaults else {}, {})] + [parse_variant(s) for s in a.variant]
    results: dict[str, list[dict]] = {n: [] for n, _, _ in variants}
    for _ in range(a.rounds):
        for name, ppo, run in variants:
            results[name].append(time_variant(env, ppo, run, a.iterations))
    env.close()
    load = os.getloadavg()[0]
    print(f"{a.num_envs} environments, {a.iterations} iterations x {a.rounds} rounds, load average {load:.2f} "
          f"on {os.cpu_count()} cores")
    print(f"{'variant':<28} {'s/it':>6} {'collect s':>9} {'update s':>8} {'env s':>6} {'steps/s':>8} "
          f"{'collect steps/s':>15} {'update share':>12} {'collect CPU s':>13} {'update CPU s':>12}")
    for name, rows in results.items():
        m = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
        print(f"{name:<28} {m['iteration_s']:6.2f} {m['collection_s']:9.2f} {m['update_s']:8.2f} "
              f"{m['env_step_s']:6.2f} {m['steps_per_s']:8.0f} {m['collection_steps_per_s']:15.0f} "
              f"{m['update_share']:12.2f} {m['collection_cpu_s']:13.2f} {m['update_cpu_s']:12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
