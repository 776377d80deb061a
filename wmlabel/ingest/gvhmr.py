"""GVHMR ``hmr4d_results.pt`` reader: ``smpl_params_global`` (SMPL, 30 fps), a gravity-aligned y-up
world with the floor at no known height: turned to Z-up and put on the ground per clip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.bodymodel import choose_skeleton
from wmlabel.ingest.common import clip_id_for, float_array, source_record
from wmlabel.ingest.skeleton import human_motion_from_smpl
from wmlabel.safe_load import load_torch

GVHMR_FPS = 30.0


def _smpl_params(d, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(global_orient (N, 3), body_pose (N, 63), transl (N, 3), betas or None) of a loaded result."""
    if not isinstance(d, dict) or "smpl_params_global" not in d:
        raise InputError("not a GVHMR result: no 'smpl_params_global'", path)
    g = d["smpl_params_global"]
    if not isinstance(g, dict):
        raise InputError(f"'smpl_params_global' is a {type(g).__name__}, expected a dict of tensors", path)
    missing = [k for k in ("global_orient", "body_pose", "transl") if k not in g]
    if missing:
        raise InputError(f"'smpl_params_global' lacks {missing}", path)
    go = float_array(g["global_orient"], "smpl_params_global.global_orient", path, width=3)
    bp = float_array(g["body_pose"], "smpl_params_global.body_pose", path, width=63)
    tr = float_array(g["transl"], "smpl_params_global.transl", path, width=3)
    betas = float_array(g["betas"], "smpl_params_global.betas", path) if g.get("betas") is not None else None
    if len(go) == 0:
        raise InputError("has 0 frames", path)
    if not len(go) == len(bp) == len(tr):
        raise InputError(
            f"'smpl_params_global' fields disagree on the frame count (global_orient {len(go)}, "
            f"body_pose {len(bp)}, transl {len(tr)})",
            path,
        )
    return go, bp, tr, betas


def read_gvhmr(path: str | Path, body_model_dir=None, height_m: float | None = None, fps: float | None = None):
    """One GVHMR result → [HumanMotion]. ``fps`` overrides GVHMR's 30 fps (the file does not store it).

    Read with ``torch.load(weights_only=True)`` (:func:`wmlabel.safe_load.load_torch`): GVHMR saves
    plain dicts of tensors, so a file holding any other object is refused before it can run."""
    path = Path(path)
    go, bp, tr, betas = _smpl_params(load_torch(path), path)
    if not (np.isfinite(go).all() and np.isfinite(bp).all() and np.isfinite(tr).all()):
        raise InputError("non-finite SMPL parameters", path)
    if betas is not None and betas.ndim == 2:
        betas = betas.mean(axis=0)  # GVHMR predicts a shape per frame; the subject has one
    rate = float(fps) if fps is not None else GVHMR_FPS
    skel = choose_skeleton("smpl", "neutral", betas, body_model_dir, height_m)
    md = {
        "source": source_record(path, "gvhmr"),
        "ingest": {
            "model_type": "smpl",
            "gender": "neutral",
            "betas": None if betas is None else betas.tolist(),
            "source_fps": rate,
        },
    }
    return [human_motion_from_smpl(go, bp, tr, rate, clip_id_for(path), skel, y_up=True, floor="stance", metadata=md)]
