"""Stage 2: policy fine-tuning with the weightlessness mechanism (WM) gating the torques.

The WM (``wmtrain.wm_gate``) runs inside the environment; its output also joins the actor's observation
(group ``"wm"``), which changes the observation space: the stage-1 policy is therefore loaded into a network
whose first layer is wider by K, with the new input weights set to zero so the fine-tuned policy starts out
computing exactly what the stage-1 policy did (the paper: 5000 iterations of imitation, then 2000 with the WM).

Library API::

    result = finetune("runs/sit", "wm/best.pt", "runs/sit_ft", iterations=2000)
    policy, env = load_run_policy("runs/sit_ft", reference=ref, num_envs=50)   # any run kind (wmtrain.runs)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import torch

from wmlabel.errors import InputError
from wmlabel.robots import get_profile

from . import runs
from .env.reference import load_reference
from .rl import rsl_adapter as rsl
from .rl.checkpoints import checkpoints, latest_checkpoint
from .rl.training import learn_and_export, seed_everything
from .runs import KIND_BASELINE, KIND_WM_FT, KIND_WM_NO_FT, load_run_policy, make_run_env, read_run
from .wm_gate import WMGate, future_reference_frames, wm_hooks

__all__ = ["KIND_BASELINE", "KIND_WM_FT", "KIND_WM_NO_FT", "FinetuneResult", "WMGate", "finetune",
           "future_reference_frames", "load_run_policy", "load_widened", "make_run_env", "read_run",
           "widen_state_dict", "wm_hooks"]


def widen_state_dict(state: dict, extra_inputs: int) -> dict:
    """A model state dict with ``extra_inputs`` more inputs appended at the end of its observation.

    rsl_rl's ``MLPModel`` concatenates its observation groups in order (stage 2 appends ``"wm"``). The first
    layer gets zero columns, so the output does not depend on the new inputs until training changes them; the
    empirical normaliser gets mean 0, variance 1, std 1 for them (w ∈ [0, 1] needs no rescaling to start with)
    and keeps its sample count."""
    out = {k: v.clone() for k, v in state.items()}
    w = out[rsl.FIRST_LAYER_WEIGHT]
    out[rsl.FIRST_LAYER_WEIGHT] = torch.cat([w, torch.zeros(w.shape[0], extra_inputs, dtype=w.dtype)], dim=1)
    for key, fill in rsl.NORMALIZER_STATS:
        if key in out:
            v = out[key]
            out[key] = torch.cat([v, torch.full(v.shape[:-1] + (extra_inputs,), fill, dtype=v.dtype)], dim=-1)
    return out


def load_widened(runner, checkpoint: str | Path | dict, extra_inputs: int, device: str = "cpu") -> int:
    """Load a stage-1 rsl_rl checkpoint into ``runner`` (whose actor and critic take ``extra_inputs`` more);
    returns the stage-1 iteration. The optimiser's moments start fresh (they belong to the old shapes), but its
    learning rate continues from stage 1's (the adaptive schedule's last value), as a resumed run would: restarting
    at the configured 1e-3 made the first fine-tuning updates undo the stage-1 policy in our small-budget runs.
    ``checkpoint`` is a file (read as plain tensors only) or a dict from ``rsl_adapter.read_checkpoint``."""
    ck = checkpoint if isinstance(checkpoint, dict) else rsl.read_checkpoint(checkpoint, device)
    actor, critic = rsl.model_modules(runner.alg)
    actor.load_state_dict(widen_state_dict(ck[rsl.ACTOR_STATE], extra_inputs))
    critic.load_state_dict(widen_state_dict(ck[rsl.CRITIC_STATE], extra_inputs))
    lr = rsl.checkpoint_learning_rate(ck)
    if lr is not None:
        rsl.set_learning_rate(runner.alg, lr)
    return int(ck.get(rsl.ITERATION) or 0)


def stage2_env_config(env_cfg, terminations: str = "robot"):
    """The environment stage 2 trains in: stage 1's where its curricula end (no assistance, final widths), with
    episodes ended by the robot (``terminations="robot"``: a body other than the feet on the ground, or the pelvis
    below ``fall_pelvis_height_m`` — the evaluation's fall rule) instead of stage 1's tracking thresholds. Under the
    WM a relaxed robot drops onto a seat lower than the reference's; a tracking threshold on the root height
    would end that episode with the termination penalty for doing what the WM is for. ``"tracking"`` keeps
    stage 1's terminations."""
    from .env.config import TERMINATION_MODES

    if terminations not in TERMINATION_MODES:
        raise InputError(f"terminations must be one of {', '.join(TERMINATION_MODES)}, got '{terminations}'")
    env_cfg = env_cfg.after_curriculum()
    return dataclasses.replace(env_cfg, terminations=dataclasses.replace(env_cfg.terminations, mode=terminations))


@dataclass
class FinetuneResult:
    run_dir: Path
    stage1_iterations: int
    iterations: int
    initial: dict
    final: dict
    exported: list[Path] = field(default_factory=list)


def _check_start(stage1_run: Path, run_dir: Path, device: str) -> tuple[dict, Path, dict]:
    """(stage-1 run.json, its latest checkpoint, the checkpoint read safely), after refusing a wrong start or an
    occupied --out."""
    saved = read_run(stage1_run)
    if saved["kind"] != KIND_BASELINE:
        raise InputError(f"is a '{saved['kind']}' run; fine-tuning starts from a stage-1 run (wmtrain ppo without "
                         "--wm)", stage1_run)
    ck = latest_checkpoint(stage1_run)
    if checkpoints(run_dir):
        raise InputError("already holds checkpoints; pick another --out", run_dir)
    if run_dir.resolve() == stage1_run.resolve():
        raise InputError("--out must differ from the stage-1 run directory", run_dir)
    runs.check_device(device)
    return saved, ck, rsl.read_checkpoint(ck, device)


def finetune(
    stage1_run: str | Path,
    wm_checkpoint: str | Path,
    run_dir: str | Path,
    *,
    iterations: int = 2000,
    num_envs: int | None = None,
    device: str = "cpu",
    seed: int | None = None,
    labels_dir: str | Path | None = None,
    eval_steps: int | None = None,
    torch_threads: int = 1,
    terminations: str = "robot",
) -> FinetuneResult:
    """Stage 2: continue the stage-1 run's latest policy for ``iterations`` PPO iterations with the WM in the loop.

    The environment, PPO settings and clip are the stage-1 run's; the actor and critic take the WM output as
    extra inputs (zero-initialised weights, so iteration 0 acts exactly like the stage-1 policy). Checkpoint
    numbering continues from stage 1 (stage 1 of 5000 iterations + 2000 → ``model_6999.pt``). Episodes end by the
    robot's fall, not by tracking error (:func:`stage2_env_config`; ``terminations="tracking"`` keeps stage 1's)."""
    stage1_run, run_dir = Path(stage1_run), Path(run_dir)
    saved, ck, stage1_state = _check_start(stage1_run, run_dir, device)
    wm_checkpoint = Path(wm_checkpoint).resolve()
    env_cfg, ppo_cfg = runs.run_configs(saved)
    env_cfg = stage2_env_config(env_cfg, terminations)  # where stage 1's curricula ended; falls end episodes
    num_envs = int(num_envs or saved.get("num_envs", 64))
    seed = int(saved.get("seed", 0)) if seed is None else int(seed)
    seed_everything(seed, device, torch_threads)

    labels = labels_dir or saved["labels"]
    profile = get_profile(env_cfg.robot)
    clips = saved.get("clips", [saved["clip_id"]])  # every stage-1 clip
    ref = [load_reference(labels, c, profile, env_cfg.control_dt_s) for c in clips]
    run = {**saved, "kind": KIND_WM_FT, "wm": str(wm_checkpoint), "stage1_run": str(stage1_run.resolve()),
           "stage1_checkpoint": ck.name, "labels": str(Path(labels).resolve()), "num_envs": num_envs, "seed": seed,
           "device": device, "env": env_cfg.to_dict()}
    env = make_run_env(run, ref, env_cfg, num_envs, device, seed)
    eval_env = make_run_env(run, ref, runs.eval_env_config(env_cfg), num_envs, device, seed + 10_000)
    runs.write_run(run_dir, run)
    runner = runs.make_runner(env, ppo_cfg, run_dir, device)
    stage1_iter = load_widened(runner, stage1_state, env.extra_obs_dim, device)
    rsl.set_next_iteration(runner, stage1_iter + 1)
    tail = learn_and_export(runner, env, eval_env, run_dir, iterations=iterations, device=device,
                            eval_steps=eval_steps or env.max_episode_length,
                            summary={"stage1_iterations": stage1_iter + 1, "wm": str(wm_checkpoint)})
    return FinetuneResult(run_dir, stage1_iter + 1, iterations, tail.initial, tail.final, tail.exported)
