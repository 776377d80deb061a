"""A run directory's policy checkpoints (``model_<it>.pt``, rsl_rl's naming; see ``rsl_adapter``)."""

from __future__ import annotations

from pathlib import Path

from wmlabel.errors import InputError

from .rsl_adapter import checkpoint_iteration


def checkpoints(run_dir: str | Path) -> list[Path]:
    """rsl_rl checkpoints of a run, by iteration (empty when the directory does not exist)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    found = [(checkpoint_iteration(f), f) for f in run_dir.glob("model_*.pt")]
    return [f for it, f in sorted(x for x in found if x[0] is not None)]


def latest_checkpoint(run_dir: str | Path) -> Path:
    """The run's last checkpoint; InputError when it has none."""
    found = checkpoints(run_dir)
    if not found:
        raise InputError("has no checkpoint (model_<it>.pt)", run_dir)
    return found[-1]
