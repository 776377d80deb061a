"""Stage 2: the weightlessness mechanism (WM) in the control loop, and policy fine-tuning under it.

Paper, "Weightless-Action Policy Fine-tune": each control step the trained WM network predicts a relax
level per joint, w_t = W_θ[q_h, q_t, q^r_f], from the robot's OWN current and past joint positions and the
reference's future frames from the current phase; the joint torques become τ_t = τ(a_t) · w_t (applied
after the effort clip by the environment, see ``wmtrain/env/vec_env.py``). The WM output also joins the
actor's observation (group ``"wm"``), which changes the observation space: the stage-1 policy is therefore
loaded into a network whose first layer is wider by K, with the new input weights set to zero so the
fine-tuned policy starts out computing exactly what the stage-1 policy did (the paper: 5000 iterations of
imitation, then 2000 with the WM).

Library API::

    gate = WMGate.from_checkpoint("wm/best.pt", num_envs=64)          # or wm_hooks(path, num_envs)
    env = G1TrackingEnv(ref, cfg, num_envs=64, **gate.hooks())
    result = finetune("runs/sit", "wm/best.pt", "runs/sit_ft", iterations=2000)
    policy, env = load_run_policy("runs/sit_ft", reference=ref, num_envs=50)   # any run kind
"""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from wmlabel import dataset as wds
from wmlabel.errors import InputError

# run.json "kind" of the three run types the evaluation compares (the paper's ablation rows).
KIND_BASELINE = "baseline"  # stage-1 imitation, no WM (wmtrain ppo)
KIND_WM_NO_FT = "wm_no_ft"  # WM applied from the start (wmtrain ppo --wm)
KIND_WM_FT = "wm_ft"  # stage-1 policy fine-tuned with the WM (wmtrain finetune)


# ============================================================ the WM inside the environment
def future_reference_frames(ref_dof_pos_rad: np.ndarray, phase: np.ndarray, future_frames: int) -> np.ndarray:
    """q^r_f: the reference's joint positions at frames k, k+1, ..., k+l−1 from each env's phase k (rad).

    The same layout as the WM's training windows with δ = 0 (``wmtrain.windows``); past the clip's end
    the last frame repeats (the windows' edge rule). ``ref_dof_pos_rad`` (T, K), ``phase`` (N,) → (N, l, K)."""
    T = len(ref_dof_pos_rad)
    idx = np.clip(np.asarray(phase, dtype=np.int64)[:, None] + np.arange(future_frames)[None, :], 0, T - 1)
    return ref_dof_pos_rad[idx]


class WMGate:
    """The WM network run batched over an environment's robots; its output gates torques and is observed.

    Each control step ``update(env)`` (called from the observation hook, i.e. once per env step, after
    physics and after episode resets) feeds the WM the robot's own current joint positions
    ``env.qpos[:, env.qpos_adr]`` and the reference's future frames from each env's current phase; the
    WM's own history buffer therefore holds the robot's past joint positions, never the reference's.
    Environments that were just reset (episode length 0) get a fresh WM state first. The w computed from
    the state after step t gates the torques of step t+1 and is what the actor sees when choosing a_{t+1}.
    """

    def __init__(self, wm, joint_index: np.ndarray | None = None, source: str | None = None):
        self.wm = wm  # WMInference
        self.joint_index = joint_index  # env joint order → WM joint order (None: identical)
        self.source = source
        self.num_joints = wm.num_joints
        self.w: np.ndarray | None = None  # (N, K) env joint order, last output
        self.last_q_now: np.ndarray | None = None  # (N, K) WM order: the last input, for inspection/tests
        self.last_q_future: np.ndarray | None = None  # (N, l, K)

    @classmethod
    def from_checkpoint(cls, path: str | Path, num_envs: int, device: str = "cpu", joint_names: list[str] | None = None, control_dt_s: float | None = None) -> "WMGate":
        from wmtrain.wm.checkpoint import load_bundle
        from wmtrain.wm.inference import WMInference

        bundle = load_bundle(path, device)
        if control_dt_s is not None and abs(bundle.timestep_hz * control_dt_s - 1.0) > 1e-6:
            raise InputError(f"WM was trained at {bundle.timestep_hz:g} Hz but the environment steps at {1.0 / control_dt_s:g} Hz", path)
        index = None
        if joint_names is not None and list(joint_names) != list(bundle.joint_names):
            missing = sorted(set(bundle.joint_names) - set(joint_names))
            if missing or len(joint_names) != len(bundle.joint_names):
                raise InputError(f"WM joints do not match the robot's (missing {missing[:4]})", path)
            index = np.array([list(joint_names).index(n) for n in bundle.joint_names])
        return cls(WMInference.from_bundle(bundle, num_envs=num_envs, device=device), index, str(path))

    # -------------------------------------------------------------- input
    def wm_input(self, env) -> tuple[np.ndarray, np.ndarray]:
        """(q_t, q^r_f) for every env in the WM's joint order: the robot's joints now, the reference's next l frames."""
        q_now = env.qpos[:, env.qpos_adr]
        phase = np.minimum(env.ref_step, env.reference.num_steps - 1)
        q_future = future_reference_frames(env.reference.dof_pos_rad, phase, self.wm.future_frames)
        if self.joint_index is not None:
            q_now, q_future = q_now[:, self.joint_index], q_future[:, :, self.joint_index]
        return q_now, q_future

    def update(self, env) -> np.ndarray:
        """One WM step for every env (resetting the WM state of envs whose episode just started) → w (N, K) in [0, 1]."""
        fresh = np.nonzero(env.episode_length_buf.cpu().numpy() == 0)[0]
        if len(fresh):
            self.wm.reset(fresh if len(fresh) < env.num_envs else None)
        q_now, q_future = self.wm_input(env)
        self.last_q_now, self.last_q_future = q_now, q_future
        w = np.asarray(self.wm.step(q_now.astype(np.float32), q_future.astype(np.float32)), dtype=np.float64)
        if self.joint_index is not None:
            out = np.empty_like(w)
            out[:, self.joint_index] = w
            w = out
        self.w = np.clip(w, 0.0, 1.0)
        return self.w

    # --------------------------------------------------------------- hooks
    def torque_gate(self, env) -> np.ndarray:
        """The env's ``torque_gate`` hook: the w of the current state (computed by the last observation)."""
        if self.w is None:
            self.update(env)
        return self.w

    def extra_obs(self, env) -> np.ndarray:
        """The env's ``extra_obs`` hook (observation group ``"wm"``): advances the WM one step."""
        return self.update(env).astype(np.float32)

    def hooks(self) -> dict:
        """Keyword arguments for ``G1TrackingEnv``: torque gate, extra observation and its size."""
        return {"torque_gate": self.torque_gate, "extra_obs": self.extra_obs, "extra_obs_dim": self.num_joints}


def wm_hooks(wm_checkpoint: str | Path, num_envs: int, device: str = "cpu", profile=None, control_dt_s: float | None = None) -> dict:
    """``G1TrackingEnv`` keyword arguments that put the WM of ``wm_checkpoint`` into the loop (own state per env set)."""
    names = list(profile.joint_names) if profile is not None else None
    gate = WMGate.from_checkpoint(wm_checkpoint, num_envs, device=device, joint_names=names, control_dt_s=control_dt_s)
    return gate.hooks()


# ============================================================ widening the stage-1 networks
def widen_state_dict(state: dict, extra_inputs: int) -> dict:
    """A model state dict with ``extra_inputs`` more inputs appended at the end of its observation.

    rsl_rl's ``MLPModel`` concatenates its observation groups in order (stage 2 appends ``"wm"``). The first
    layer ``mlp.0.weight`` gets zero columns, so the output does not depend on the new inputs until training
    changes them; the empirical normaliser gets mean 0, variance 1, std 1 for them (w ∈ [0, 1] needs no
    rescaling to start with) and keeps its sample count."""
    out = {k: v.clone() for k, v in state.items()}
    w = out["mlp.0.weight"]
    out["mlp.0.weight"] = torch.cat([w, torch.zeros(w.shape[0], extra_inputs, dtype=w.dtype)], dim=1)
    for key, fill in (("obs_normalizer._mean", 0.0), ("obs_normalizer._var", 1.0), ("obs_normalizer._std", 1.0)):
        if key in out:
            v = out[key]
            out[key] = torch.cat([v, torch.full(v.shape[:-1] + (extra_inputs,), fill, dtype=v.dtype)], dim=-1)
    return out


def load_widened(runner, checkpoint: str | Path, extra_inputs: int, device: str = "cpu") -> int:
    """Load a stage-1 rsl_rl checkpoint into ``runner`` (whose actor and critic take ``extra_inputs`` more);
    returns the stage-1 iteration. The optimiser's moments start fresh (they belong to the old shapes), but its
    learning rate continues from stage 1's (the adaptive schedule's last value), as a resumed run would: restarting
    at the configured 1e-3 made the first fine-tuning updates undo the stage-1 policy in our small-budget runs."""
    ck = torch.load(str(checkpoint), map_location=device, weights_only=False)
    alg = runner.alg
    alg._raw_actor.load_state_dict(widen_state_dict(ck["actor_state_dict"], extra_inputs))
    alg._raw_critic.load_state_dict(widen_state_dict(ck["critic_state_dict"], extra_inputs))
    groups = (ck.get("optimizer_state_dict") or {}).get("param_groups") or []
    if groups and "lr" in groups[0]:
        alg.learning_rate = float(groups[0]["lr"])
        for g in alg.optimizer.param_groups:
            g["lr"] = alg.learning_rate
    return int(ck.get("iter", 0))


# ============================================================ runs
def read_run(run_dir: str | Path) -> dict:
    """A run directory's run.json, with its ``kind`` filled in (baseline / wm_no_ft / wm_ft)."""
    run_dir = Path(run_dir)
    f = run_dir / "run.json"
    if not f.is_file():
        raise InputError("is not a run directory (no run.json)", run_dir)
    try:
        saved = json.loads(f.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"run.json is not valid JSON ({exc})", f) from None
    saved.setdefault("kind", KIND_WM_NO_FT if saved.get("wm") else KIND_BASELINE)
    return saved


def _configs(saved: dict):
    from .env.config import EnvConfig
    from .ppo import PPOConfig

    env_cfg = EnvConfig.from_dict(saved["env"])
    ppo_cfg = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in saved["ppo"].items()})
    return env_cfg, ppo_cfg


def make_run_env(saved: dict, reference, env_cfg, num_envs: int, device: str, seed: int, wm_device: str | None = None):
    """The environment of a run for ``reference``: with the run's WM in the loop when the run has one."""
    from wmlabel.robots import get_profile

    from .env.vec_env import G1TrackingEnv

    profile = get_profile(env_cfg.robot)
    hooks = {}
    if saved.get("wm"):
        hooks = wm_hooks(saved["wm"], num_envs, wm_device or device, profile, env_cfg.control_dt_s)
    return G1TrackingEnv(reference, env_cfg, num_envs=num_envs, device=device, seed=seed, profile=profile, **hooks)


def load_run_policy(run_dir: str | Path, *, reference=None, num_envs: int = 1, device: str = "cpu", seed: int | None = None,
                    env_overrides: dict | None = None, labels_dir: str | Path | None = None):
    """(policy, env) of any run kind: the latest checkpoint's deterministic actor and an environment for
    ``reference`` (default: the run's own clip), with the WM gate when the run was trained with one."""
    from .env.config import EnvConfig
    from .env.reference import load_reference
    from .ppo import checkpoints, make_runner
    from wmlabel.robots import get_profile

    run_dir = Path(run_dir)
    saved = read_run(run_dir)
    cks = checkpoints(run_dir)
    if not cks:
        raise InputError("has no checkpoint (model_<it>.pt)", run_dir)
    env_d = dict(saved["env"])
    for k, v in (env_overrides or {}).items():
        env_d[k] = {**env_d.get(k, {}), **v} if isinstance(v, dict) else v
    env_cfg = EnvConfig.from_dict(env_d)
    _, ppo_cfg = _configs(saved)
    if reference is None:
        reference = load_reference(labels_dir or saved["labels"], saved["clip_id"], get_profile(env_cfg.robot), env_cfg.control_dt_s)
    env = make_run_env(saved, reference, env_cfg, num_envs, device, int(saved.get("seed", 0)) if seed is None else seed)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the networks on construction
        runner = make_runner(env, ppo_cfg, None, device)
    runner.load(str(cks[-1]), map_location=device)
    return runner.get_inference_policy(device), env


@dataclass
class FinetuneResult:
    run_dir: Path
    stage1_iterations: int
    iterations: int
    initial: dict
    final: dict
    exported: list[Path] = field(default_factory=list)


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
) -> FinetuneResult:
    """Stage 2: continue the stage-1 run's latest policy for ``iterations`` PPO iterations with the WM in the loop.

    The environment, PPO settings and clip are the stage-1 run's; the actor and critic take the WM output as
    extra inputs (zero-initialised weights, so iteration 0 acts exactly like the stage-1 policy). Checkpoint
    numbering continues from stage 1 (stage 1 of 5000 iterations + 2000 → ``model_6999.pt``)."""
    from .ppo import _eval_cfg, checkpoints, evaluate, export_actor, make_runner
    from .env.reference import load_reference
    from wmlabel.robots import get_profile

    stage1_run, run_dir = Path(stage1_run), Path(run_dir)
    saved = read_run(stage1_run)
    if saved["kind"] != KIND_BASELINE:
        raise InputError(f"is a '{saved['kind']}' run; fine-tuning starts from a stage-1 run (wmtrain ppo without --wm)", stage1_run)
    cks = checkpoints(stage1_run)
    if not cks:
        raise InputError("has no checkpoint (model_<it>.pt)", stage1_run)
    if run_dir.exists() and checkpoints(run_dir):
        raise InputError("already holds checkpoints; pick another --out", run_dir)
    if Path(run_dir).resolve() == stage1_run.resolve():
        raise InputError("--out must differ from the stage-1 run directory", run_dir)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError("CUDA is not available on this machine; use --device cpu", device)
    wm_checkpoint = Path(wm_checkpoint).resolve()
    env_cfg, ppo_cfg = _configs(saved)
    env_cfg = env_cfg.after_curriculum()  # stage 2 continues where stage 1's curricula ended (no assistance)
    num_envs = int(num_envs or saved.get("num_envs", 64))
    seed = int(saved.get("seed", 0)) if seed is None else int(seed)
    torch.manual_seed(seed)
    np.random.seed(seed)
    if torch_threads and device == "cpu":
        torch.set_num_threads(torch_threads)

    labels = labels_dir or saved["labels"]
    profile = get_profile(env_cfg.robot)
    ref = [load_reference(labels, c, profile, env_cfg.control_dt_s) for c in saved.get("clips", [saved["clip_id"]])]  # all stage-1 clips
    run = {**saved, "kind": KIND_WM_FT, "wm": str(wm_checkpoint), "stage1_run": str(stage1_run.resolve()), "stage1_checkpoint": cks[-1].name,
           "labels": str(Path(labels).resolve()), "num_envs": num_envs, "seed": seed, "device": device}
    env = make_run_env(run, ref, env_cfg, num_envs, device, seed)
    eval_env = make_run_env(run, ref, _eval_cfg(env_cfg), num_envs, device, seed + 10_000)
    eval_steps = eval_steps or env.max_episode_length
    run_dir.mkdir(parents=True, exist_ok=True)
    wds.atomic_write_text(run_dir / "run.json", json.dumps(run, indent=2, default=list))
    runner = make_runner(env, ppo_cfg, run_dir, device)
    stage1_iter = load_widened(runner, cks[-1], env.extra_obs_dim, device)
    runner.current_learning_iteration = stage1_iter + 1
    policy = runner.get_inference_policy(device)
    initial = evaluate(eval_env, policy, eval_steps)
    runner.alg.train_mode()
    runner.learn(iterations, init_at_random_ep_len=False)
    policy = runner.get_inference_policy(device)
    final = evaluate(eval_env, policy, eval_steps)
    exported = export_actor(runner, env, run_dir)
    summary = {"stage1_iterations": stage1_iter + 1, "iterations_this_run": iterations, "iterations_total": runner.current_learning_iteration + 1,
               "num_envs": num_envs, "env_steps_this_run": iterations * ppo_cfg.num_steps_per_env * num_envs, "wm": str(wm_checkpoint),
               "initial": initial, "final": final}
    wds.atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2))
    env.close()
    eval_env.close()
    return FinetuneResult(run_dir, stage1_iter + 1, iterations, initial, final, exported)


def asdict_result(r: FinetuneResult) -> dict:
    d = asdict(r)
    d["run_dir"] = str(r.run_dir)
    d["exported"] = [str(p) for p in r.exported]
    return d
