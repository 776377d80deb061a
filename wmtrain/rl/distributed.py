"""torchrun ranks: who this process is, and a check that every rank holds the same parameters.

rsl-rl-lib trains data-parallel when ``WORLD_SIZE`` > 1 (torchrun's ``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK``):
parameters are broadcast from rank 0 before learning; gradients, the adaptive learning rate's KL and the
observation normaliser's statistics are all-reduced. Each process steps its own ``num_envs`` environments
(seed + rank); rank 0 alone evaluates, saves checkpoints and exports.
"""

from __future__ import annotations

import hashlib
import os

import torch


def dist_info() -> tuple[int, int, int]:
    """(rank, local_rank, world_size) from torchrun's environment (0, 0, 1 outside torchrun)."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


def params_checksum(module: torch.nn.Module) -> str:
    """SHA-256 of a module's parameters (bytes, in state-dict order): equal across ranks when in sync."""
    h = hashlib.sha256()
    for t in module.state_dict().values():
        h.update(t.detach().to("cpu").contiguous().numpy().tobytes())
    return h.hexdigest()


def gather_checksums(modules: list[torch.nn.Module]) -> list[str]:
    """Every rank's checksum of ``modules`` (collective: every rank must call it)."""
    mine = "".join(params_checksum(m) for m in modules)
    out: list = [None] * torch.distributed.get_world_size()
    torch.distributed.all_gather_object(out, mine)
    return out
