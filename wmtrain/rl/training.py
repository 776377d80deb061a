"""The training tail shared by stage 1 and stage 2: evaluate, learn, evaluate, export, write the summary.

Under torchrun every rank learns (rsl_rl all-reduces the updates); rank 0 alone evaluates, exports and writes
``summary.json``, and the ranks' parameter checksums are recorded to show they stayed in sync.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from wmlabel import dataset as wds

from . import rsl_adapter as rsl
from .distributed import dist_info, gather_checksums
from .export import export_actor
from .rollout import evaluate


@dataclass
class TailResult:
    iterations_total: int  # iterations of the run so far, earlier stages and resumed parts included
    initial: dict  # evaluation before this part of training (empty on ranks > 0)
    final: dict  # and after it
    exported: list[Path] = field(default_factory=list)


def seed_everything(seed: int, device: str, torch_threads: int) -> None:
    """Seed torch and numpy; cap torch's CPU threads (the physics already uses every core)."""
    torch.manual_seed(seed)
    np.random.seed(seed)
    if torch_threads and device == "cpu":
        torch.set_num_threads(torch_threads)


def learn_and_export(
    runner,
    env,
    eval_env,
    run_dir: Path,
    *,
    iterations: int,
    device: str,
    eval_steps: int,
    summary: dict,
    keep_history: bool = False,
) -> TailResult:
    """Evaluate ``runner``'s policy on ``eval_env``, learn ``iterations`` PPO iterations on ``env``, evaluate
    again, export the actor and write ``summary.json`` (``summary`` plus the common fields). ``keep_history``
    appends the previous summary (a resumed run). Closes both environments."""
    rank, _, world = dist_info()
    policy = runner.get_inference_policy(device)
    initial = evaluate(eval_env, policy, eval_steps) if rank == 0 else {}
    runner.alg.train_mode()
    runner.learn(iterations, init_at_random_ep_len=False)
    done = rsl.iterations_done(runner)
    checksums = gather_checksums(list(rsl.model_modules(runner.alg))) if world > 1 else None
    if rank != 0:
        env.close()
        return TailResult(done, {}, {}, [])
    final = evaluate(eval_env, runner.get_inference_policy(device), eval_steps)
    exported = export_actor(runner, env, run_dir)
    steps = iterations * runner.cfg["num_steps_per_env"] * env.num_envs * world
    doc = {
        **summary,
        "iterations_total": done,
        "iterations_this_run": iterations,
        "num_envs": env.num_envs,
        "env_steps_this_run": steps,
        "initial": initial,
        "final": final,
    }
    if checksums is not None:
        doc["distributed"] = {
            "world_size": world,
            "backend": str(torch.distributed.get_backend()),
            "param_checksums": checksums,
        }
    prev = run_dir / "summary.json"
    if keep_history and prev.is_file():
        old = json.loads(prev.read_text())
        doc["history"] = old.get("history", []) + [old]
    wds.atomic_write_text(prev, json.dumps(doc, indent=2))
    env.close()
    eval_env.close()
    return TailResult(done, initial, final, exported)
