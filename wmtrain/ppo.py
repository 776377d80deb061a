"""Stage-1 imitation: rsl_rl PPO (asymmetric actor-critic) on the G1 tracking environment.

Library API (the CLI ``wmtrain ppo`` / ``wmtrain play`` is a thin layer over it)::

    run = train(labels_dir, clip_id, run_dir, num_envs=..., iterations=..., device="cpu", seed=0)
    policy, env = load_policy(run_dir)          # for play / evaluation

The run directory's files are described in ``wmtrain.runs``; the PPO plumbing (runner settings, the rsl_rl
adapter, checkpoints, evaluation, export) lives in ``wmtrain.rl``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from wmlabel.errors import InputError

from . import runs
from .env.config import EnvConfig
from .rl import rsl_adapter as rsl
from .rl.checkpoints import checkpoints
from .rl.config import PPOConfig, runner_config
from .rl.distributed import dist_info
from .rl.export import export_actor
from .rl.rollout import Rollout, evaluate, rollout_policy
from .rl.training import learn_and_export, seed_everything
from .runs import make_env, make_runner

__all__ = ["PPOConfig", "Rollout", "TrainResult", "checkpoints", "evaluate", "export_actor", "load_policy",
           "make_env", "make_runner", "rollout_policy", "runner_config", "train"]


@dataclass
class TrainResult:
    run_dir: Path
    iterations: int
    initial: dict
    final: dict
    exported: list[Path] = field(default_factory=list)


def train(
    labels_dir: str | Path,
    clip_id: str | list[str],
    run_dir: str | Path,
    *,
    num_envs: int = 64,
    iterations: int = 100,
    device: str = "cpu",
    seed: int = 0,
    resume: bool = False,
    env_cfg: EnvConfig | None = None,
    ppo_cfg: PPOConfig | None = None,
    eval_steps: int | None = None,
    torch_threads: int = 1,
    wm_checkpoint: str | Path | None = None,
    backend: str | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue) a tracking policy for one clip; export the actor.

    ``wm_checkpoint`` puts a WM network in the loop from the start (the paper's "WM w/o ft" row); ``backend``
    is the physics, "cpu" or "warp" (None: "cpu", or the run's own on resume). ``torch_threads`` caps
    PyTorch's intra-op threads: the physics already uses every core through MuJoCo's rollout pool, and
    small MLPs gain nothing from more threads on the CPU.

    Under torchrun (``WORLD_SIZE`` > 1, see ``wmtrain.launch``) every process steps its own ``num_envs``
    environments (seed + rank) on ``cuda:<LOCAL_RANK>`` (or the CPU with gloo); rank 0 alone evaluates,
    writes run.json, checkpoints, the exported actor and summary.json."""
    rank, local_rank, world = dist_info()
    if world > 1 and device.startswith("cuda"):
        device = f"cuda:{local_rank}"
    run_dir = Path(run_dir)
    existing = _check_start(run_dir, resume, device)
    saved = runs.read_run(run_dir) if resume else {}
    resume_from = rsl.read_checkpoint(existing[-1], device) if resume else None  # refused before anything is built
    if resume:
        env_cfg, ppo_cfg = runs.run_configs(saved)
        wm_checkpoint = wm_checkpoint or saved.get("wm")
    env_cfg = env_cfg or EnvConfig()
    ppo_cfg = ppo_cfg or PPOConfig()
    backend = backend or saved.get("backend", "cpu")
    seed_everything(seed, device, torch_threads)

    env = make_env(labels_dir, clip_id, env_cfg, num_envs, device, seed + rank, backend=backend,
                   **runs.gate_hooks(wm_checkpoint, env_cfg, num_envs, device))
    eval_env = None
    if rank == 0:
        eval_env = make_env(labels_dir, clip_id, runs.eval_env_config(env_cfg), num_envs, device, seed + 10_000,
                            backend=backend, **runs.gate_hooks(wm_checkpoint, env_cfg, num_envs, device))
        kind = {"kind": runs.KIND_WM_NO_FT, "wm": str(Path(wm_checkpoint).resolve())} if wm_checkpoint \
            else {"kind": runs.KIND_BASELINE}
        runs.write_run(run_dir, {
            "labels": str(Path(labels_dir).resolve()), "clip_id": runs.clip_list(clip_id)[0],
            "clips": runs.clip_list(clip_id), "num_envs": num_envs, "seed": seed,
            "device": device, "backend": backend, "nproc": world, "env": env_cfg.to_dict(), "ppo": asdict(ppo_cfg),
            **kind})
    runner = make_runner(env, ppo_cfg, run_dir, device)
    if resume_from is not None:
        rsl.load_checkpoint(runner, resume_from, device, path=existing[-1])
    tail = learn_and_export(runner, env, eval_env, run_dir, iterations=iterations, device=device,
                            eval_steps=eval_steps or env.max_episode_length, summary={}, keep_history=resume)
    return TrainResult(run_dir, tail.iterations_total, tail.initial, tail.final, tail.exported)


def _check_start(run_dir: Path, resume: bool, device: str) -> list[Path]:
    """The run's checkpoints, after refusing to overwrite one or to resume from none."""
    existing = checkpoints(run_dir)
    if existing and not resume:
        raise InputError(f"already holds checkpoints ({existing[-1].name}); pass --resume to continue or pick "
                         "another --out", run_dir)
    if resume and not existing:
        raise InputError("has no checkpoint to resume from", run_dir)
    runs.check_device(device)
    return existing


def load_policy(run_dir: str | Path, *, num_envs: int = 1, device: str = "cpu", labels_dir: str | Path | None = None,
                env_overrides: dict | None = None):
    """(policy, env): the latest checkpoint's deterministic actor and an environment for its clip
    (with the run's WM gate when it has one; see :func:`wmtrain.runs.load_run_policy`)."""
    return runs.load_run_policy(run_dir, num_envs=num_envs, device=device, labels_dir=labels_dir,
                                env_overrides=env_overrides)
