"""Stage-1 imitation: rsl_rl PPO (asymmetric actor-critic) on the G1 tracking environment.

Library API (the CLI ``wmtrain ppo`` / ``wmtrain play`` is a thin layer over it)::

    run = train(labels_dir, clip_id, run_dir, num_envs=..., iterations=..., device="cpu", seed=0)
    policy, env = load_policy(run_dir)          # for play / evaluation

A run directory holds ``run.json`` (inputs and every config), rsl_rl checkpoints ``model_<it>.pt``,
TensorBoard event files, ``exported/policy.pt`` (TorchScript) + ``exported/policy.onnx`` + ``exported/policy.json``
(observation layout, action scale, default pose) and ``summary.json`` (initial vs. final evaluation).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from wmlabel import dataset as wds
from wmlabel.errors import InputError

from .env import observations as obs_mod
from .env.config import EnvConfig


@dataclass
class PPOConfig:
    """rsl_rl runner settings; defaults from BeyondMimic/mjlab (README §7) unless noted."""

    num_steps_per_env: int = 24
    save_interval: int = 50
    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = True  # absolute angles and heights of different scales → empirical normalisation
    init_std: float = 0.5  # BeyondMimic: 1.0; see docs/env.md "PPO" for why smaller on CPU budgets
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.005
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0


def runner_config(cfg: PPOConfig, extra_groups: tuple[str, ...] = ()) -> dict:
    """The ``train_cfg`` dict of rsl-rl-lib 5.x's ``OnPolicyRunner``.

    Observation groups: the actor reads ``actor`` (+ ``wm`` in stage 2), the critic ``actor`` +
    ``privileged`` (root linear velocity, friction, push force) — the paper's asymmetric PPO."""
    extra = list(extra_groups)
    return {
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "logger": "tensorboard",
        "check_for_nan": True,
        "obs_groups": {"actor": ["actor"] + extra, "critic": ["actor", "privileged"] + extra},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": cfg.num_learning_epochs,
            "num_mini_batches": cfg.num_mini_batches,
            "clip_param": cfg.clip_param,
            "gamma": cfg.gamma,
            "lam": cfg.lam,
            "value_loss_coef": cfg.value_loss_coef,
            "entropy_coef": cfg.entropy_coef,
            "learning_rate": cfg.learning_rate,
            "max_grad_norm": cfg.max_grad_norm,
            "use_clipped_value_loss": True,
            "schedule": cfg.schedule,
            "desired_kl": cfg.desired_kl,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.actor_hidden_dims),
            "activation": cfg.activation,
            "obs_normalization": cfg.obs_normalization,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": cfg.init_std, "std_type": "scalar"},
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": cfg.activation,
            "obs_normalization": cfg.obs_normalization,
        },
    }


def checkpoints(run_dir: str | Path) -> list[Path]:
    """rsl_rl checkpoints of a run, by iteration."""
    found = []
    for f in Path(run_dir).glob("model_*.pt"):
        m = re.fullmatch(r"model_(\d+)\.pt", f.name)
        if m:
            found.append((int(m.group(1)), f))
    return [f for _, f in sorted(found)]


def make_env(labels_dir, clip_id: str, env_cfg: EnvConfig, num_envs: int, device: str, seed: int, **hooks):
    from wmlabel.robots import get_profile

    from .env.reference import load_reference
    from .env.vec_env import G1TrackingEnv

    profile = get_profile(env_cfg.robot)
    clips = [clip_id] if isinstance(clip_id, str) else list(clip_id)  # several clips: a motion library
    refs = [load_reference(labels_dir, c, profile, env_cfg.control_dt_s) for c in clips]
    return G1TrackingEnv(refs if len(refs) > 1 else refs[0], env_cfg, num_envs=num_envs, device=device, seed=seed, profile=profile, **hooks)


def make_runner(env, ppo_cfg: PPOConfig, run_dir: str | Path | None, device: str):
    from rsl_rl.runners import OnPolicyRunner

    from .distributed import DistributedRunner, dist_info  # [warp backend]

    extra = ("wm",) if getattr(env, "extra_obs", None) is not None else ()
    cls = DistributedRunner if dist_info()[2] > 1 else OnPolicyRunner  # [warp backend] under torchrun: rsl_rl's distributed PPO
    return cls(env, runner_config(ppo_cfg, extra), log_dir=str(run_dir) if run_dir else None, device=device)


def evaluate(env, policy, num_steps: int) -> dict:
    """Roll ``policy`` (obs TensorDict → actions) for ``num_steps`` control steps in every environment.

    Returns mean return and length of the episodes that ended (fall or clip end) plus those still
    running at the end (counted as they stand), the fall fraction and the number of episodes."""
    N = env.num_envs
    ret = np.zeros(N)
    length = np.zeros(N)
    returns, lengths, falls = [], [], 0
    obs = env.reset()
    with torch.inference_mode():
        for _ in range(num_steps):
            obs, rew, dones, extras = env.step(policy(obs))
            ret += rew.cpu().numpy()
            length += 1
            done = dones.cpu().numpy().astype(bool)
            tout = extras["time_outs"].cpu().numpy().astype(bool)
            falls += int((done & ~tout).sum())
            for i in np.nonzero(done)[0]:
                returns.append(ret[i])
                lengths.append(length[i])
            ret[done] = 0.0
            length[done] = 0
    returns += list(ret[length > 0])
    lengths += list(length[length > 0])
    return {
        "mean_return": float(np.mean(returns)),
        "mean_length_steps": float(np.mean(lengths)),
        "fall_episodes": falls,
        "episodes": len(returns),
        "steps": num_steps,
    }


def _eval_cfg(env_cfg: EnvConfig) -> EnvConfig:
    """Evaluation: every episode starts at the clip's first frame (so length measures survival), falls judged by
    the robot, no assistance or curriculum; DR stays on."""
    return env_cfg.evaluation()


@dataclass
class TrainResult:
    run_dir: Path
    iterations: int
    initial: dict
    final: dict
    exported: list[Path] = field(default_factory=list)


def train(
    labels_dir: str | Path,
    clip_id: str,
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
    wm_checkpoint: str | Path | None = None,  # [wm hook] WM in the loop from the start (the paper's "WM w/o ft")
    backend: str | None = None,  # [warp backend] physics: "cpu" | "warp" (None: "cpu", or the run's own on resume)
) -> TrainResult:
    """Train (or, with ``resume``, continue) a tracking policy for one clip; export the actor.

    ``torch_threads`` caps PyTorch's intra-op threads: the physics already uses every core through
    MuJoCo's rollout pool, and small MLPs gain nothing from more threads on the CPU.

    [warp backend] Under torchrun (``WORLD_SIZE`` > 1, see ``wmtrain.distributed``) every process steps its own
    ``num_envs`` environments (seed + rank) on ``cuda:<LOCAL_RANK>`` (or the CPU with gloo); rank 0 alone
    evaluates, writes run.json, checkpoints, the exported actor and summary.json."""
    from .distributed import dist_info, gather_checksums  # [warp backend]

    rank, local_rank, world = dist_info()  # [warp backend]
    if world > 1 and device.startswith("cuda"):
        device = f"cuda:{local_rank}"
    run_dir = Path(run_dir)
    existing = checkpoints(run_dir) if run_dir.exists() else []
    if existing and not resume:
        raise InputError(f"already holds checkpoints ({existing[-1].name}); pass --resume to continue or pick another --out", run_dir)
    if resume and not existing:
        raise InputError("has no checkpoint to resume from", run_dir)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError("CUDA is not available on this machine; use --device cpu", device)
    if resume:
        saved = json.loads((run_dir / "run.json").read_text())
        env_cfg = EnvConfig.from_dict(saved["env"])
        ppo_cfg = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in saved["ppo"].items()})
        wm_checkpoint = wm_checkpoint or saved.get("wm")  # [wm hook]
    env_cfg = env_cfg or EnvConfig()
    ppo_cfg = ppo_cfg or PPOConfig()
    backend = backend or (saved.get("backend", "cpu") if resume else "cpu")  # [warp backend]
    torch.manual_seed(seed)
    np.random.seed(seed)
    if torch_threads and device == "cpu":
        torch.set_num_threads(torch_threads)

    hooks = _wm_hooks(wm_checkpoint, env_cfg, num_envs, device)  # [wm hook]
    env = make_env(labels_dir, clip_id, env_cfg, num_envs, device, seed + rank, backend=backend, **hooks)  # [warp backend] seed + rank
    eval_env = make_env(labels_dir, clip_id, _eval_cfg(env_cfg), num_envs, device, seed + 10_000, backend=backend, **_wm_hooks(wm_checkpoint, env_cfg, num_envs, device)) if rank == 0 else None  # [warp backend]
    eval_steps = eval_steps or env.max_episode_length
    if rank == 0:  # [warp backend]
        run_dir.mkdir(parents=True, exist_ok=True)
        wds.atomic_write_text(run_dir / "run.json", json.dumps({
            "labels": str(Path(labels_dir).resolve()), "clip_id": clip_id if isinstance(clip_id, str) else clip_id[0],
            "clips": [clip_id] if isinstance(clip_id, str) else list(clip_id), "num_envs": num_envs, "seed": seed, "device": device,
            "backend": backend, "nproc": world,  # [warp backend]
            "env": env_cfg.to_dict(), "ppo": asdict(ppo_cfg),
            **({"kind": "wm_no_ft", "wm": str(Path(wm_checkpoint).resolve())} if wm_checkpoint else {"kind": "baseline"}),  # [wm hook]
        }, indent=2, default=list))
    runner = make_runner(env, ppo_cfg, run_dir, device)
    if resume:
        runner.load(str(existing[-1]), map_location=device)
        runner.current_learning_iteration += 1  # rsl_rl stores the last finished iteration
    policy = runner.get_inference_policy(device)
    initial = evaluate(eval_env, policy, eval_steps) if rank == 0 else {}  # [warp backend]
    runner.alg.train_mode()
    runner.learn(iterations, init_at_random_ep_len=False)
    policy = runner.get_inference_policy(device)
    dist_rec = None  # [warp backend] every rank's parameter checksum: equal when the ranks stayed in sync
    if world > 1:
        dist_rec = {"world_size": world, "backend": str(torch.distributed.get_backend()), "param_checksums": gather_checksums(runner)}
    if rank != 0:
        env.close()
        return TrainResult(run_dir, runner.current_learning_iteration + 1, {}, {}, [])
    final = evaluate(eval_env, policy, eval_steps)
    exported = export_actor(runner, env, run_dir)
    summary = {"iterations_total": runner.current_learning_iteration + 1, "iterations_this_run": iterations, "num_envs": num_envs,
               "env_steps_this_run": iterations * ppo_cfg.num_steps_per_env * num_envs * world, "initial": initial, "final": final}
    if dist_rec:  # [warp backend]
        summary["distributed"] = dist_rec
    prev = run_dir / "summary.json"
    if resume and prev.is_file():
        summary["history"] = json.loads(prev.read_text()).get("history", []) + [json.loads(prev.read_text())]
    wds.atomic_write_text(prev, json.dumps(summary, indent=2))
    env.close()
    eval_env.close()
    return TrainResult(run_dir, runner.current_learning_iteration + 1, initial, final, exported)


def _wm_hooks(wm_checkpoint, env_cfg: EnvConfig, num_envs: int, device: str) -> dict:  # [wm hook]
    """Environment hooks that put a WM network in the loop (none without a checkpoint); see wmtrain/finetune.py."""
    if not wm_checkpoint:
        return {}
    from wmlabel.robots import get_profile

    from .finetune import wm_hooks

    return wm_hooks(wm_checkpoint, num_envs, device, get_profile(env_cfg.robot), env_cfg.control_dt_s)


def export_actor(runner, env, run_dir: str | Path) -> list[Path]:
    """TorchScript and ONNX of the deterministic actor (input: the concatenated actor groups) + its I/O description."""
    out = Path(run_dir) / "exported"
    runner.export_policy_to_jit(str(out), "policy.pt")
    files = [out / "policy.pt"]
    try:
        runner.export_policy_to_onnx(str(out), "policy.onnx")
        files.append(out / "policy.onnx")
    except Exception as exc:  # ONNX export depends on optional exporter pieces; TorchScript is always there
        print(f"warning: ONNX export failed ({exc}); TorchScript written")
    K = env.num_actions
    desc = {
        "input": "concatenation of the actor observation groups " + str(runner.cfg["obs_groups"]["actor"]),
        "actor_frame": [{"name": n, "offset": o, "size": s} for n, o, s in obs_mod.layout(obs_mod.actor_terms(K))],
        "history_steps": env.cfg.history_steps,
        "actor_size": obs_mod.actor_size(K, env.cfg.history_steps) + env.extra_obs_dim,
        "output": "action a (K); joint targets q* = default_pose_rad + action_scale_rad ⊙ a, PD in the motors",
        "joint_names": list(env.profile.joint_names),
        "default_pose_rad": env.default_dof.tolist(),
        "action_scale_rad": env.action_scale.tolist(),
        "kp_nm_rad": env.kp_nominal.tolist(),
        "kd_nm_s_rad": env.kd_nominal.tolist(),
        "control_dt_s": env.cfg.control_dt_s,
    }
    wds.atomic_write_text(out / "policy.json", json.dumps(desc, indent=2))
    files.append(out / "policy.json")
    return files


def load_policy(run_dir: str | Path, *, num_envs: int = 1, device: str = "cpu", labels_dir: str | Path | None = None, env_overrides: dict | None = None):
    """(policy, env): the latest checkpoint's deterministic actor and an environment for its clip
    (with the run's WM gate when it has one; see :func:`wmtrain.finetune.load_run_policy`)."""
    from .finetune import load_run_policy

    return load_run_policy(run_dir, num_envs=num_envs, device=device, labels_dir=labels_dir, env_overrides=env_overrides)


@dataclass
class Rollout:
    """One environment's roll-out: qpos per control step (the first is the start state) and rewards."""

    qpos: np.ndarray  # (S+1, nq)
    ref_step: np.ndarray  # (S+1,)
    rewards: np.ndarray  # (S,)
    fell_at: int | None  # step index of a fall, None when the clip was tracked to its end


def rollout_policy(policy, env, num_steps: int | None = None) -> Rollout:
    """Run env 0 of ``env`` deterministically from a reset until its first episode ends (or ``num_steps``)."""
    num_steps = num_steps or env.max_episode_length
    obs = env.reset()
    qpos, steps, rewards, fell = [env.qpos[0].copy()], [int(env.ref_step[0])], [], None
    with torch.inference_mode():
        for k in range(num_steps):
            obs, rew, dones, extras = env.step(policy(obs))
            rewards.append(float(rew[0]))
            if bool(dones[0]):
                if not bool(extras["time_outs"][0]):
                    fell = k
                break
            qpos.append(env.qpos[0].copy())
            steps.append(int(env.ref_step[0]))
    return Rollout(np.array(qpos), np.array(steps), np.array(rewards), fell)
