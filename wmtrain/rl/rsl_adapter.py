"""The one module that touches rsl-rl-lib beyond its runner's public methods.

Supported: rsl-rl-lib 6.x (``pyproject.toml`` bounds it to >=6,<7; 5.0.1 trains in one process but does not
all-reduce the observation normaliser across ranks, so ``--nproc`` ranks drift apart). Each internal relied on
is named here and has its own test in ``tests/test_rl_adapter.py``, so an upgrade that changes one breaks this
file and that test, loudly:

- ``OnPolicyRunner._configure_multi_gpu`` and the attributes it sets (``gpu_world_size``, ``gpu_global_rank``,
  ``gpu_local_rank``, ``is_distributed``, ``cfg["multi_gpu"]``): overridden to allow gloo on CPUs;
- the algorithm's uncompiled models ``PPO._raw_actor`` / ``_raw_critic`` (what checkpoints hold);
- ``OnPolicyRunner.current_learning_iteration``: the last finished iteration after ``learn`` or a load, ``None``
  before any; the next ``learn`` starts at it + 1;
- checkpoint dict keys (``actor_state_dict``, ``critic_state_dict``, ``optimizer_state_dict``, ``iter``) and
  the ``MLPModel`` state-dict keys (``mlp.0.weight``, ``obs_normalizer._mean`` / ``_var`` / ``_std``);
- checkpoint files ``model_<it>.pt``, written by ``learn`` every ``save_interval`` iterations and at the end;
- ``PPO.learning_rate`` and ``PPO.optimizer`` (the adaptive schedule's current value);
- ``PPO.load(checkpoint_dict, load_cfg, strict)``: used instead of ``OnPolicyRunner.load``, which unpickles
  with arbitrary objects allowed (a checkpoint from elsewhere could run code); ours reads plain tensors only;
- ``GaussianDistribution`` (its constructor arguments, ``sample()`` after ``update()``, and the torch ``Normal``
  it keeps in ``_distribution``) and the ``distribution_cfg["class_name"]`` lookup of a ``"module:Class"``
  string: :class:`CorrelatedGaussian` replaces only ``sample`` (temporally correlated exploration noise);
- ``PPO.update`` drawing its mini-batches from ``storage.mini_batch_generator(num_mini_batches, num_epochs)``,
  ``actor.output_distribution_params`` (what the last forward pass gave), ``actor.get_kl_divergence``, the
  ``algorithm["class_name"]`` lookup, and the loss dict's means over ``num_learning_epochs × num_mini_batches``:
  :class:`KLStopPPO` ends an update early by ending that generator.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import re
import time
from importlib.metadata import version
from pathlib import Path

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.modules.distribution import GaussianDistribution
from rsl_rl.runners import OnPolicyRunner

from wmlabel.errors import InputError
from wmlabel.safe_load import load_torch
from wmtrain.state_check import check_state_dict, network_io

from .distributed import dist_info
from .update_threads import ThreadChooser

RSL_RL_VERSION = version("rsl-rl-lib")
RSL_RL_MAJOR = int(RSL_RL_VERSION.split(".")[0])
SUPPORTED_MAJORS = (6,)
if RSL_RL_MAJOR not in SUPPORTED_MAJORS:
    raise ImportError(
        f"rsl-rl-lib {RSL_RL_VERSION} is not supported (6.x); install with: pip install -c constraints.txt -e ."
    )

#: Keys of the dict ``OnPolicyRunner.save`` writes.
ACTOR_STATE, CRITIC_STATE, OPTIMIZER_STATE, ITERATION = (
    "actor_state_dict",
    "critic_state_dict",
    "optimizer_state_dict",
    "iter",
)
#: ``MLPModel``'s first linear layer and its empirical normaliser's statistics (with their neutral fill values).
FIRST_LAYER_WEIGHT = "mlp.0.weight"
NORMALIZER_STATS = (("obs_normalizer._mean", 0.0), ("obs_normalizer._var", 1.0), ("obs_normalizer._std", 1.0))

_CHECKPOINT_NAME = re.compile(r"model_(\d+)\.pt")


# ------------------------------------------------------------------ checkpoint files
def checkpoint_name(iteration: int) -> str:
    """The file name ``learn`` gives the checkpoint taken after ``iteration`` (0-based)."""
    return f"model_{int(iteration)}.pt"


def checkpoint_iteration(path: str | Path) -> int | None:
    """The iteration of a checkpoint file name, None for any other file."""
    m = _CHECKPOINT_NAME.fullmatch(Path(path).name)
    return int(m.group(1)) if m else None


def read_checkpoint(path: str | Path, device: str = "cpu") -> dict:
    """A runner checkpoint as plain tensors and numbers (``weights_only=True``): anything else is refused."""
    ck = load_torch(path, what="policy checkpoint", device=device)
    missing = [k for k in (ACTOR_STATE, CRITIC_STATE, ITERATION) if not isinstance(ck, dict) or k not in ck]
    if missing:
        raise InputError(f"not an rsl_rl policy checkpoint (missing {', '.join(missing)})", path)
    return ck


# ------------------------------------------------------------------ runners
class DistributedRunner(OnPolicyRunner):
    """rsl_rl's ``OnPolicyRunner`` whose multi-process set-up also accepts the CPU (gloo), not only NCCL."""

    def _configure_multi_gpu(self) -> None:
        self.gpu_global_rank, self.gpu_local_rank, self.gpu_world_size = dist_info()
        self.is_distributed = self.gpu_world_size > 1
        if not self.is_distributed:
            self.gpu_local_rank = self.gpu_global_rank = 0
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {
            "global_rank": self.gpu_global_rank,
            "local_rank": self.gpu_local_rank,
            "world_size": self.gpu_world_size,
        }
        cuda = str(self.device).startswith("cuda")
        if cuda and self.device != f"cuda:{self.gpu_local_rank}":
            raise ValueError(
                f"device '{self.device}' does not match local rank {self.gpu_local_rank} "
                f"(expected cuda:{self.gpu_local_rank})"
            )
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(
                backend="nccl" if cuda else "gloo", rank=self.gpu_global_rank, world_size=self.gpu_world_size
            )
        if cuda:
            torch.cuda.set_device(self.gpu_local_rank)


def new_runner(env, train_cfg: dict, log_dir: str | Path | None, device: str, *, quiet: bool = False):
    """An on-policy runner for ``env`` (the distributed one under torchrun); ``quiet`` hides its printout."""
    cls = DistributedRunner if dist_info()[2] > 1 else OnPolicyRunner
    out = contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext()
    with out:  # rsl_rl prints the networks on construction
        return cls(env, train_cfg, log_dir=str(log_dir) if log_dir else None, device=device)


def model_modules(alg) -> tuple[torch.nn.Module, torch.nn.Module]:
    """(actor, critic) as saved in checkpoints: the uncompiled modules."""
    return alg._raw_actor, alg._raw_critic


def iterations_done(runner) -> int:
    """Iterations finished so far (after ``learn`` or a checkpoint load): the last one's index + 1."""
    it = runner.current_learning_iteration
    return 0 if it is None else int(it) + 1


def set_next_iteration(runner, iteration: int) -> None:
    """Make the next ``learn`` number its first iteration ``iteration`` (and its checkpoints accordingly)."""
    runner.current_learning_iteration = int(iteration) - 1 if iteration > 0 else None


def load_checkpoint(runner, checkpoint: str | Path | dict, device: str = "cpu", path: str | Path | None = None) -> int:
    """Load a checkpoint (a file, read safely, or a dict from :func:`read_checkpoint` read from ``path``) into
    ``runner``: weights, optimiser and iteration; returns the iterations done. Tensors that do not fit the runner's
    networks are an InputError naming the file and the tensor."""
    ck = checkpoint if isinstance(checkpoint, dict) else read_checkpoint(checkpoint, device)
    path = path if isinstance(checkpoint, dict) else checkpoint
    for key, module in ((ACTOR_STATE, runner.alg._raw_actor), (CRITIC_STATE, runner.alg._raw_critic)):
        check_state_dict(module, ck[key], path, what=key, context=network_io(module))
    try:
        runner.alg.load(ck, None, True)
    except (ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise InputError(f"does not fit this run's networks ({type(exc).__name__}: {str(exc)[:160]})", path) from None
    done = int(ck[ITERATION]) + 1
    set_next_iteration(runner, done)
    return done


def set_learning_rate(alg, lr: float) -> None:
    """Set PPO's current (actor) learning rate, from which the adaptive schedule continues: every parameter group
    when actor and critic share the rate, the actor's group when the critic has its own (:class:`KLStopPPO`)."""
    alg.learning_rate = float(lr)
    groups = alg.optimizer.param_groups
    for group in groups[:1] if getattr(alg, "separate_critic", False) else groups:
        group["lr"] = alg.learning_rate


def checkpoint_learning_rate(ck: dict) -> float | None:
    """The learning rate stored with a checkpoint's optimiser state (None when it has none)."""
    groups = (ck.get(OPTIMIZER_STATE) or {}).get("param_groups") or []
    return float(groups[0]["lr"]) if groups and "lr" in groups[0] else None


# ------------------------------------------------------------------ exploration noise
#: ``distribution_cfg["class_name"]`` of :class:`CorrelatedGaussian` (rsl_rl resolves "module:Class" strings).
CORRELATED_GAUSSIAN = f"{__name__}:CorrelatedGaussian"


class CorrelatedGaussian(GaussianDistribution):
    """rsl_rl's Gaussian policy whose exploration noise is correlated in time (an AR(1) process per environment).

    A rollout action is a_t = μ_t + σ ⊙ ε_t with ε_t = ρ ε_{t−1} + √(1 − ρ²) η_t, η_t ~ N(0, I): every ε_t is
    still N(0, I), so the per-step density PPO's ratio and entropy use (that of N(μ_t, σ²)) is unchanged, but
    successive perturbations point the same way for ≈ 1 / (1 − ρ) control steps. White noise at 50 Hz averages
    out within the ≈ 0.3 s a standing robot takes to tip over; a correlated push lasts long enough to change the
    outcome, so its advantage is visible to PPO (Hollenstein, Martius & Piater 2024, "Colored noise in PPO").
    ρ = 0 is rsl_rl's white noise. The noise state persists across episodes (its marginal does not depend on
    that), restarts when the batch shape changes, and only rollouts (run without gradients) advance it. Only
    ``sample`` differs; the mean, log-probability, entropy and KL are the parent's, so deterministic evaluation
    and exported actors are unaffected."""

    def __init__(self, output_dim: int, init_std: float = 1.0, std_range: tuple[float, float] = (1e-6, 1e6),
                 std_type: str = "scalar", learn_std: bool = True, noise_correlation: float = 0.0) -> None:
        super().__init__(output_dim, init_std=init_std, std_range=std_range, std_type=std_type, learn_std=learn_std)
        if not 0.0 <= noise_correlation < 1.0:
            raise ValueError(f"noise_correlation must be in [0, 1), got {noise_correlation}")
        self.noise_correlation = float(noise_correlation)
        self._noise: torch.Tensor | None = None

    def sample(self) -> torch.Tensor:
        if torch.is_grad_enabled():
            # PPO's update re-runs the actor stochastically on mini-batches for the log-probabilities and
            # discards the sample; rollouts run under ``torch.inference_mode``. Only rollouts advance the noise.
            return super().sample()
        dist = self._distribution
        eta = torch.randn_like(dist.mean)
        rho = self.noise_correlation
        if self._noise is None or self._noise.shape != eta.shape or self._noise.device != eta.device:
            self._noise = eta
        else:
            self._noise = rho * self._noise + (1.0 - rho * rho) ** 0.5 * eta
        return dist.mean + dist.stddev * self._noise


# ------------------------------------------------------------------ PPO with a KL stop
#: ``algorithm["class_name"]`` of :class:`KLStopPPO`.
KL_STOP_PPO = f"{__name__}:KLStopPPO"
LR_FLOOR, LR_CEILING = 1e-5, 1e-2  # rsl_rl's adaptive schedule's bounds


class KLStopPPO(PPO):
    """rsl_rl's PPO whose actor update ends once the policy has moved by more than ``kl_stop × desired_kl`` from the
    rollout's, while the critic keeps its own learning rate and trains on every planned mini-batch (Spinning Up's
    PPO: early stopping on ``target_kl`` for the policy, ``train_v_iters`` steps at ``vf_lr`` for the value).

    rsl_rl's adaptive schedule measures the KL of every mini-batch but only divides the learning rate by 1.5,
    down to a 1e-5 floor; at the floor nothing bounds how far the 5 epochs × 4 mini-batches of one update move
    the policy, and every update overshoots the trust region. Here, before each mini-batch step after the first,
    the mean KL between the rollout's action distribution and the current policy's on that mini-batch (one extra
    forward pass of the actor) is compared with the limit and the actor's remaining steps are skipped once it is
    above. ``kl_stop = 0`` never stops the actor.

    rsl_rl's single optimiser gives actor and critic one rate, the one the actor's trust region sets (3e-5 here);
    with the stop the critic would then get 1–3 such steps per iteration, too few to follow returns of tens.
    With ``critic_learning_rate > 0`` the optimiser holds two parameter groups — the actor's at the adaptive rate,
    the critic's at that fixed rate — and the adaptive rule (rate / 1.5 when a mini-batch's KL is above
    2 × desired_kl, × 1.5 below desired_kl / 2, within [1e-5, 1e-2]) is applied here to the actor's group only;
    after a stop the critic alone takes the remaining mini-batches (value loss only). ``critic_learning_rate = 0``
    is rsl_rl's shared rate and joint steps (with the stop, the critic stops too).
    The update runs with ``update_threads`` torch threads (0: one or every core, whichever the clock says is
    faster, :class:`~wmtrain.rl.update_threads.ThreadChooser`) and gives the caller's setting back.
    Under several processes the KL is averaged over the ranks, so all stop at the same step. ``update_steps``,
    ``critic_steps`` and ``update_kl`` hold the last update's actor steps, critic steps and measured KL."""

    def __init__(self, *args, kl_stop: float = 0.0, critic_learning_rate: float = 0.0, update_threads: int = 1,
                 **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # 0 = chosen by the clock between one thread and this process's share of the cores (update_threads.py)
        self.threads = ThreadChooser(int(update_threads), max(1, (os.cpu_count() or 1) // dist_info()[2]))
        if not kl_stop >= 0.0 or not critic_learning_rate >= 0.0:
            raise ValueError(f"kl_stop and critic_learning_rate must be >= 0, got {kl_stop}, {critic_learning_rate}")
        self.kl_stop = float(kl_stop)
        self.critic_learning_rate = float(critic_learning_rate)
        if self.critic_learning_rate > 0.0:
            critic_params = list(self.critic.parameters())
            ids = {id(q) for q in critic_params}
            actor_params = [q for q in dict.fromkeys(self.actor.parameters()) if id(q) not in ids]
            self.optimizer = type(self.optimizer)(
                [{"params": actor_params, "lr": self.learning_rate},
                 {"params": critic_params, "lr": self.critic_learning_rate}]
            )
        self.update_steps = 0
        self.critic_steps = 0
        self.update_kl = 0.0
        self._adaptive = self.schedule == "adaptive"

    @property
    def separate_critic(self) -> bool:
        return self.critic_learning_rate > 0.0

    def _kl_since_rollout(self, batch) -> float:
        """Mean KL(rollout policy ‖ current policy) on ``batch``: one forward pass of the actor, with gradients
        enabled so that :class:`CorrelatedGaussian` draws throw-away white noise and the rollout noise stays."""
        with torch.enable_grad():
            self.actor(batch.observations, stochastic_output=True)
        with torch.no_grad():
            params = tuple(p.detach() for p in self.actor.output_distribution_params)
            kl = self.actor.get_kl_divergence(batch.old_distribution_params, params).mean()
            if self.is_multi_gpu:
                torch.distributed.all_reduce(kl, op=torch.distributed.ReduceOp.SUM)
                kl /= self.gpu_world_size
        return float(kl)

    def _adapt_rate(self, kl: float, stopping: bool) -> None:
        """rsl_rl's adaptive rule on a measured KL, on the actor's rate only when the critic has its own. With the
        shared rate rsl_rl applies the rule itself to the mini-batches that run, whose KL is below the limit; the
        one that stopped the update is applied here, or the rate could only rise."""
        if not self._adaptive or not self.desired_kl:
            return
        if not self.separate_critic:
            if not stopping:
                return
            groups = self.optimizer.param_groups
        else:
            groups = self.optimizer.param_groups[:1]
        if kl > 2.0 * self.desired_kl:
            self.learning_rate = max(LR_FLOOR, self.learning_rate / 1.5)
        elif 0.0 < kl < self.desired_kl / 2.0:
            self.learning_rate = min(LR_CEILING, self.learning_rate * 1.5)
        for group in groups:
            group["lr"] = self.learning_rate

    def _value_loss(self, batch) -> torch.Tensor:
        """rsl_rl's (clipped) value loss on ``batch``."""
        values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
        if not self.use_clipped_value_loss:
            return (batch.returns - values).pow(2).mean()
        clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
        return torch.max((values - batch.returns).pow(2), (clipped - batch.returns).pow(2)).mean()

    def _critic_only_steps(self, batches) -> float:
        """Value-loss steps of the critic's parameter group on ``batches``; returns the summed value loss."""
        total = 0.0
        for batch in batches:
            loss = self._value_loss(batch)
            self.optimizer.zero_grad(set_to_none=True)  # actor grads None: Adam leaves the actor untouched
            (self.value_loss_coef * loss).backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()
            total += float(loss.detach())
            self.critic_steps += 1
        return total

    def update(self) -> tuple[dict[str, float], dict[str, float]]:
        limit = self.kl_stop * (self.desired_kl or 0.0)
        measure = limit > 0.0 or (self.separate_critic and self.schedule == "adaptive")  # before it is switched
        storage = self.storage
        full = storage.mini_batch_generator
        self.update_steps, self.critic_steps, self.update_kl = 0, 0, 0.0
        extra_value = [0.0]

        def generator(num_mini_batches: int, num_epochs: int = 8):
            batches = iter(full(num_mini_batches, num_epochs))
            for batch in batches:
                if self.update_steps and measure:
                    self.update_kl = self._kl_since_rollout(batch)
                    stopping = limit > 0.0 and self.update_kl > limit
                    self._adapt_rate(self.update_kl, stopping)
                    if stopping:
                        if self.separate_critic:
                            extra_value[0] = self._critic_only_steps(itertools.chain([batch], batches))
                        return
                yield batch
                self.update_steps += 1
                self.critic_steps += 1

        storage.mini_batch_generator = generator
        schedule = self.schedule
        self._adaptive = schedule == "adaptive"
        if self.separate_critic:
            self.schedule = "fixed"  # the rule runs in the generator, on the actor's group only
        callers, n = torch.get_num_threads(), self.threads.threads()
        torch.set_num_threads(n)  # the physics is idle during the update
        t0 = time.perf_counter()
        try:
            loss, stats = super().update()
        finally:
            del storage.mini_batch_generator  # the class's method again
            self.schedule = schedule
            torch.set_num_threads(callers)
        self.threads.record(n, time.perf_counter() - t0)
        planned = self.num_learning_epochs * self.num_mini_batches
        value_sum = loss.get("value", 0.0) * planned + extra_value[0]
        loss = {k: v * planned / max(self.update_steps, 1) for k, v in loss.items()}
        loss["value"] = value_sum / max(self.critic_steps, 1)
        stats["Optimizer/update_steps"] = float(self.update_steps)
        stats["Optimizer/critic_steps"] = float(self.critic_steps)
        stats["Optimizer/update_kl"] = self.update_kl
        stats["Performance/update_threads"] = float(n)
        return loss, stats

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        """rsl_rl's load; an optimiser state with another parameter-group layout (a checkpoint of a run whose
        critic shared the actor's rate) is not loaded: the optimiser starts fresh at the checkpoint's rate."""
        cfg = dict(load_cfg if load_cfg is not None else self.get_default_load_cfg())
        groups = (loaded_dict.get(OPTIMIZER_STATE) or {}).get("param_groups") or []
        if cfg.get("optimizer") and len(groups) != len(self.optimizer.param_groups):
            cfg["optimizer"] = False
            out = super().load(loaded_dict, cfg, strict)
            lr = checkpoint_learning_rate(loaded_dict)
            if lr is not None:
                set_learning_rate(self, lr)
            return out
        return super().load(loaded_dict, cfg, strict)
