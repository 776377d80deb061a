"""Pieces every reader shares: clip ids, numeric field checks, the source record.

Readers warn through :func:`wmlabel.log.warn`: one line, ``warning: ...``, on stderr."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.errors import InputError


def clip_id_for(path: Path, suffix: str = "") -> str:
    """A clip id from a file name (``hmr4d_results`` files are named after their folder)."""
    stem = path.stem
    if stem in ("hmr4d_results",) and path.parent.name:
        stem = f"{path.parent.name}_{stem}"
    cid = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem + suffix).strip("._") or "clip"
    return cid


def float_array(value, name: str, path: Path, width: int | None = None) -> np.ndarray:
    """A field as a float64 array; with ``width`` it must be (N, width) (a flat array of N·width
    values is reshaped). InputError naming the file and the field for text, objects or a wrong shape."""
    if hasattr(value, "detach"):  # a torch tensor
        value = value.detach().cpu().numpy()
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise InputError(f"field '{name}' holds {arr.dtype} values, expected numbers", path)
    arr = arr.astype(np.float64)
    if width is not None:
        if arr.ndim == 1 and arr.size % width == 0 and arr.size > 0:
            arr = arr.reshape(-1, width)
        elif arr.ndim > 2 and int(np.prod(arr.shape[1:])) == width:  # e.g. (N, 21, 3) body poses
            arr = arr.reshape(len(arr), width)
        if arr.ndim != 2 or arr.shape[1] != width:
            raise InputError(f"field '{name}' has shape {arr.shape}, expected (N, {width})", path)
    return arr


def source_record(path: Path, fmt: str) -> dict:
    return {"file": str(path), "format": fmt, "sha256": wds.file_sha256(path)}
