"""Several processes (GPUs), one PPO: ``wmtrain ppo --nproc N`` on top of rsl_rl's distributed mode.

rsl-rl-lib 5.x trains data-parallel when ``WORLD_SIZE`` > 1 (torchrun's variables ``WORLD_SIZE``, ``RANK``,
``LOCAL_RANK``): parameters are broadcast from rank 0 before learning, gradients, the adaptive learning
rate's KL and the observation normaliser's statistics are all-reduced. Each process steps its own batch
of ``num_envs`` environments (seed + rank, so their randomisation differs); rank 0 alone logs, saves
checkpoints, evaluates and exports.

rsl_rl insists on NCCL and ``cuda:<local_rank>``; :class:`DistributedRunner` relaxes only that check so
the same code path runs on CPUs with the gloo backend (the test suite's two-process run). Everything else
is rsl_rl's own code.

:func:`launch` re-runs training under ``python -m torch.distributed.run --standalone --nproc_per_node N``;
the worker entry point is this module (``python -m wmtrain.distributed <kwargs.json>``).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner


def dist_info() -> tuple[int, int, int]:
    """(rank, local_rank, world_size) from torchrun's environment (0, 0, 1 outside torchrun)."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


class DistributedRunner(OnPolicyRunner):
    """rsl_rl's ``OnPolicyRunner`` whose multi-process set-up also accepts the CPU (gloo)."""

    def _configure_multi_gpu(self) -> None:
        self.gpu_global_rank, self.gpu_local_rank, self.gpu_world_size = dist_info()
        self.is_distributed = self.gpu_world_size > 1
        if not self.is_distributed:
            self.gpu_local_rank = self.gpu_global_rank = 0
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {"global_rank": self.gpu_global_rank, "local_rank": self.gpu_local_rank, "world_size": self.gpu_world_size}
        cuda = str(self.device).startswith("cuda")
        if cuda and self.device != f"cuda:{self.gpu_local_rank}":
            raise ValueError(f"device '{self.device}' does not match local rank {self.gpu_local_rank} (expected cuda:{self.gpu_local_rank})")
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="nccl" if cuda else "gloo", rank=self.gpu_global_rank, world_size=self.gpu_world_size)
        if cuda:
            torch.cuda.set_device(self.gpu_local_rank)


def params_checksum(module: torch.nn.Module) -> str:
    """SHA-256 of a module's parameters (bytes, in state-dict order): equal across ranks when in sync."""
    h = hashlib.sha256()
    for t in module.state_dict().values():
        h.update(t.detach().to("cpu").contiguous().numpy().tobytes())
    return h.hexdigest()


def gather_checksums(runner) -> list[str]:
    """Every rank's actor+critic checksum (collective: every rank must call it)."""
    mine = params_checksum(runner.alg._raw_actor) + params_checksum(runner.alg._raw_critic)
    out: list = [None] * torch.distributed.get_world_size()
    torch.distributed.all_gather_object(out, mine)
    return out


def launch(nproc: int, train_kwargs: dict, *, backend_args: list[str] | None = None) -> int:
    """Run ``wmtrain.ppo.train(**train_kwargs)`` in ``nproc`` processes under torchrun; returns its exit code.

    ``train_kwargs`` must be JSON-able (configs as dicts: ``env_cfg`` → EnvConfig.to_dict(), ``ppo_cfg`` → asdict)."""
    run_dir = Path(train_kwargs["run_dir"])
    created = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    spec = run_dir / "_launch.json"
    spec.write_text(json.dumps(train_kwargs, default=str, indent=2))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={int(nproc)}", *(backend_args or []),
           "-m", "wmtrain.distributed", str(spec)]
    rc = 1
    try:
        rc = subprocess.call(cmd)
        return rc
    finally:
        spec.unlink(missing_ok=True)
        if rc != 0 and created and not any(run_dir.iterdir()):
            run_dir.rmdir()  # nothing partial left behind by a run that failed to start


def worker(spec_path: str) -> None:
    """One torchrun process: rebuild the configs and call ``train``."""
    from dataclasses import fields

    from .env.config import EnvConfig
    from .ppo import PPOConfig, train

    kw = json.loads(Path(spec_path).read_text())
    if kw.get("env_cfg") is not None:
        kw["env_cfg"] = EnvConfig.from_dict(kw["env_cfg"])
    if kw.get("ppo_cfg") is not None:
        names = {f.name for f in fields(PPOConfig)}
        kw["ppo_cfg"] = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in kw["ppo_cfg"].items() if k in names})
    labels, clip, run_dir = kw.pop("labels_dir"), kw.pop("clip_id"), kw.pop("run_dir")
    try:
        train(labels, clip, run_dir, **kw)
    finally:
        if torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


if __name__ == "__main__":
    worker(sys.argv[1])
