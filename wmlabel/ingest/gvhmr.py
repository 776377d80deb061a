"""GVHMR ``hmr4d_results.pt`` reader: ``smpl_params_global`` (SMPL, 30 fps), a gravity-aligned y-up
world with the floor at no known height: turned to Z-up and put on the ground per clip."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.common import choose_skeleton, clip_id_for, source_record
from wmlabel.ingest.skeleton import human_motion_from_smpl

GVHMR_FPS = 30.0


def _np(v) -> np.ndarray:
    if hasattr(v, "detach"):
        v = v.detach().cpu().numpy()
    return np.asarray(v, dtype=np.float64)


def read_gvhmr(path: str | Path, body_model_dir=None, height_m: float | None = None, fps: float | None = None):
    """One GVHMR result → [HumanMotion]. ``fps`` overrides GVHMR's 30 fps (the file does not store it)."""
    import torch

    path = Path(path)
    try:
        # weights_only=False: GVHMR pickles plain dicts of tensors; only open files you trust.
        d = torch.load(path, map_location="cpu", weights_only=False)
    except (RuntimeError, OSError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError, AttributeError) as exc:
        raise InputError(f"not a readable torch file ({type(exc).__name__}: {str(exc)[:120]})", path) from None
    if not isinstance(d, dict) or "smpl_params_global" not in d:
        raise InputError("not a GVHMR result: no 'smpl_params_global'", path)
    g = d["smpl_params_global"]
    try:
        go = _np(g["global_orient"]).reshape(-1, 3)
        bp = _np(g["body_pose"]).reshape(len(go), -1)
        tr = _np(g["transl"]).reshape(len(go), 3)
        betas = _np(g["betas"]) if "betas" in g else None
    except (KeyError, ValueError) as exc:
        raise InputError(f"malformed 'smpl_params_global' ({type(exc).__name__}: {exc})", path) from None
    if bp.shape[1] != 63:
        raise InputError(f"'body_pose' has {bp.shape[1]} values per frame, expected 63", path)
    if not (np.isfinite(go).all() and np.isfinite(bp).all() and np.isfinite(tr).all()):
        raise InputError("non-finite SMPL parameters", path)
    if betas is not None and betas.ndim == 2:
        betas = betas.mean(axis=0)  # GVHMR predicts a shape per frame; the subject has one
    rate = float(fps) if fps is not None else GVHMR_FPS
    skel = choose_skeleton("smpl", "neutral", betas, body_model_dir, height_m)
    md = {"source": source_record(path, "gvhmr"), "ingest": {"model_type": "smpl", "gender": "neutral", "betas": None if betas is None else betas.tolist(), "source_fps": rate}}
    return [human_motion_from_smpl(go, bp, tr, rate, clip_id_for(path), skel, y_up=True, floor="stance", metadata=md)]
