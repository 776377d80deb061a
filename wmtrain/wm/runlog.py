"""A WM run's log: ``metrics.jsonl`` (one JSON line per epoch) and JSON-safe values."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from wmlabel.dataset import atomic_write_text


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The per-epoch metrics of a run (metrics.jsonl)."""
    path = Path(run_dir) / "metrics.jsonl"
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()] if path.is_file() else []


def truncate_metrics(path: Path, last_epoch: int) -> None:
    """Keep the metrics lines of epochs up to the checkpoint's (a crash may have left one more)."""
    if not path.is_file():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["epoch"] <= last_epoch]
    atomic_write_text(path, "".join(ln + "\n" for ln in keep))


def plain(obj):
    """JSON-safe copy with Python scalars only (NaN → None), also safe for ``torch.load(weights_only=True)``."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
