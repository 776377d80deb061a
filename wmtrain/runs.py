"""Policy run directories: what ``run.json`` holds, the environment a run trains in, and loading its policy.

A run directory (``wmtrain ppo`` or ``wmtrain finetune``) holds ``run.json`` (inputs and every config), rsl_rl
checkpoints ``model_<it>.pt``, TensorBoard event files, ``exported/`` (see ``wmtrain.rl.export``) and
``summary.json`` (initial vs. final evaluation). Its ``kind`` is one of the paper's ablation rows.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from wmlabel import dataset as wds
from wmlabel.errors import InputError
from wmlabel.robots import get_profile

from .env.config import EnvConfig
from .env.reference import load_reference
from .env.vec_env import G1TrackingEnv
from .rl import rsl_adapter as rsl
from .rl.checkpoints import latest_checkpoint
from .rl.config import PPOConfig, runner_config
from .state_check import require_fields
from .wm_gate import wm_hooks

# run.json "kind" of the three run types the evaluation compares (the paper's ablation rows).
KIND_BASELINE = "baseline"  # stage-1 imitation, no WM (wmtrain ppo)
KIND_WM_NO_FT = "wm_no_ft"  # WM applied from the start (wmtrain ppo --wm)
KIND_WM_FT = "wm_ft"  # stage-1 policy fine-tuned with the WM (wmtrain finetune)
#: what every run.json holds (``wmtrain ppo`` and ``wmtrain finetune`` write more), and the kinds
RUN_FIELDS = {"labels": "str", "clip_id": "str", "env": "dict"}


def read_run(run_dir: str | Path) -> dict:
    """A run directory's run.json, with its ``kind`` filled in (baseline / wm_no_ft / wm_ft)."""
    f = Path(run_dir) / "run.json"
    if not f.is_file():
        raise InputError("is not a run directory (no run.json)", run_dir)
    try:
        saved = json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"run.json is not valid JSON ({exc})", f) from None
    if not isinstance(saved, dict):
        raise InputError("run.json is not a JSON object", f)
    require_fields(saved, RUN_FIELDS, f, "")
    clips = saved.get("clips", [saved["clip_id"]])
    if not isinstance(clips, list) or not clips or not all(isinstance(c, str) for c in clips):
        raise InputError("'clips' is not a list of clip ids", f)
    for key in ("ppo", "wm"):
        if saved.get(key) is not None and not isinstance(saved[key], dict if key == "ppo" else str):
            raise InputError(f"'{key}' is a {type(saved[key]).__name__}", f)
    saved.setdefault("kind", KIND_WM_NO_FT if saved.get("wm") else KIND_BASELINE)
    return saved


def write_run(run_dir: Path, doc: dict) -> None:
    """Write ``run.json`` atomically (configs as plain JSON)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    wds.atomic_write_text(run_dir / "run.json", json.dumps(doc, indent=2, default=list))


def run_configs(saved: dict, env_overrides: dict | None = None) -> tuple[EnvConfig, PPOConfig]:
    """(EnvConfig, PPOConfig) of a run.json, with ``env_overrides`` merged into the env table (one level deep)."""
    env_d = dict(saved.get("env") or {})
    for k, v in (env_overrides or {}).items():
        env_d[k] = {**env_d.get(k, {}), **v} if isinstance(v, dict) else v
    return EnvConfig.from_dict(env_d), PPOConfig.from_dict(saved.get("ppo") or {})


def eval_env_config(env_cfg: EnvConfig) -> EnvConfig:
    """Evaluation: every episode starts at the clip's first frame (so length measures survival), falls judged by
    the robot, no assistance or curriculum; DR stays on."""
    return env_cfg.evaluation()


def check_device(device: str) -> None:
    """InputError for a CUDA device on a machine without one."""
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError("CUDA is not available on this machine; use --device cpu", device)


def clip_list(clip_id: str | list[str]) -> list[str]:
    """One clip id or several (a motion library) as a list."""
    return [clip_id] if isinstance(clip_id, str) else list(clip_id)


def make_env(labels_dir, clip_id: str | list[str], env_cfg: EnvConfig, num_envs: int, device: str, seed: int,
             **hooks):
    """The tracking environment of clip ``clip_id`` of a labels dataset, or of a motion library when several ids
    are given (each environment draws a clip); ``hooks`` go to ``G1TrackingEnv``."""
    profile = get_profile(env_cfg.robot)
    refs = [load_reference(labels_dir, c, profile, env_cfg.control_dt_s) for c in clip_list(clip_id)]
    return G1TrackingEnv(refs if len(refs) > 1 else refs[0], env_cfg, num_envs=num_envs, device=device, seed=seed,
                         profile=profile, **hooks)


def gate_hooks(wm_checkpoint, env_cfg: EnvConfig, num_envs: int, device: str) -> dict:
    """Environment hooks that put a WM network in the loop (none without a checkpoint)."""
    if not wm_checkpoint:
        return {}
    return wm_hooks(wm_checkpoint, num_envs, device, get_profile(env_cfg.robot), env_cfg.control_dt_s)


def make_run_env(saved: dict, reference, env_cfg, num_envs: int, device: str, seed: int, wm_device: str | None = None):
    """The environment of a run for ``reference``: with the run's WM in the loop when the run has one."""
    profile = get_profile(env_cfg.robot)
    hooks = gate_hooks(saved.get("wm"), env_cfg, num_envs, wm_device or device)
    return G1TrackingEnv(reference, env_cfg, num_envs=num_envs, device=device, seed=seed, profile=profile, **hooks)


def make_runner(env, ppo_cfg: PPOConfig, run_dir: str | Path | None, device: str, *, quiet: bool = False):
    """The PPO runner for ``env`` (its actor and critic also read group ``wm`` when the env has a WM gate)."""
    extra = ("wm",) if getattr(env, "extra_obs", None) is not None else ()
    return rsl.new_runner(env, runner_config(ppo_cfg, extra), run_dir, device, quiet=quiet)


def load_run_policy(
    run_dir: str | Path,
    *,
    reference=None,
    num_envs: int = 1,
    device: str = "cpu",
    seed: int | None = None,
    env_overrides: dict | None = None,
    labels_dir: str | Path | None = None,
):
    """(policy, env) of any run kind: the latest checkpoint's deterministic actor and an environment for
    ``reference`` (default: the run's own clip), with the WM gate when the run was trained with one.

    The checkpoint is read as plain tensors only (a crafted file is refused, never run)."""
    saved = read_run(run_dir)
    ck_path = latest_checkpoint(run_dir)
    ck = rsl.read_checkpoint(ck_path, device)  # refused before anything is built
    env_cfg, ppo_cfg = run_configs(saved, env_overrides)
    if reference is None:
        profile = get_profile(env_cfg.robot)
        reference = load_reference(labels_dir or saved["labels"], saved["clip_id"], profile, env_cfg.control_dt_s)
    env = make_run_env(saved, reference, env_cfg, num_envs, device, int(saved.get("seed", 0)) if seed is None else seed)
    runner = make_runner(env, ppo_cfg, None, device, quiet=True)
    rsl.load_checkpoint(runner, ck, device, path=ck_path)
    return runner.get_inference_policy(device), env
