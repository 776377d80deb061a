"""Several processes (GPUs), one PPO: ``wmtrain ppo --nproc N`` on top of rsl_rl's distributed mode.

:func:`launch` re-runs :func:`wmtrain.ppo.train` under ``python -m torch.distributed.run --standalone
--nproc_per_node N``; each process is this module's :func:`worker` (``python -m wmtrain.launch <kwargs.json>``).
The ranks, rsl_rl's all-reduce and the gloo fallback for CPUs are described in ``wmtrain.rl.distributed`` and
``wmtrain.rl.rsl_adapter``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import torch

from .env.config import EnvConfig
from .ppo import train
from .rl.config import PPOConfig


def launch(nproc: int, train_kwargs: dict, *, backend_args: list[str] | None = None) -> int:
    """Run ``wmtrain.ppo.train(**train_kwargs)`` in ``nproc`` processes under torchrun; returns its exit code.

    ``train_kwargs`` must be JSON-able (configs as dicts: ``env_cfg`` → EnvConfig.to_dict(), ``ppo_cfg`` →
    asdict)."""
    run_dir = Path(train_kwargs["run_dir"])
    created = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    spec = run_dir / "_launch.json"
    spec.write_text(json.dumps(train_kwargs, default=str, indent=2))
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc_per_node={int(nproc)}",
        *(backend_args or []),
        "-m",
        "wmtrain.launch",
        str(spec),
    ]
    rc = 1
    try:
        rc = subprocess.call(cmd)
        return rc
    finally:
        spec.unlink(missing_ok=True)
        if rc != 0 and created and not any(run_dir.iterdir()):
            run_dir.rmdir()  # nothing partial left behind by a run that failed to start


def worker(spec_path: str) -> None:
    """One torchrun process: rebuild the configs from the JSON spec and call ``train``."""
    kw = json.loads(Path(spec_path).read_text())
    if kw.get("env_cfg") is not None:
        kw["env_cfg"] = EnvConfig.from_dict(kw["env_cfg"])
    if kw.get("ppo_cfg") is not None:
        kw["ppo_cfg"] = PPOConfig.from_dict(kw["ppo_cfg"], spec_path)
    labels, clip, run_dir = kw.pop("labels_dir"), kw.pop("clip_id"), kw.pop("run_dir")
    try:
        train(labels, clip, run_dir, **kw)
    finally:
        if torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


if __name__ == "__main__":
    worker(sys.argv[1])
