"""AMASS ``.npz`` reader: SMPL (72 pose values), SMPL-H (156), SMPL-X (165, or ``pose_body`` /
``root_orient`` layout). World Z-up, the root rotation already holding SMPL's y-up → z-up turn."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.common import choose_skeleton, clip_id_for, source_record
from wmlabel.ingest.skeleton import human_motion_from_smpl

_POSE_WIDTH = {72: "smpl", 156: "smplh", 165: "smplx"}


def _scalar(v) -> object:
    a = np.asarray(v)
    return a.item() if a.size == 1 else a


def _text(v, default: str = "neutral") -> str:
    if v is None:
        return default
    s = _scalar(v)
    if isinstance(s, bytes):
        s = s.decode("utf-8", "replace")
    return str(s).strip().lower() or default


def load_npz(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=True) as f:  # allow_pickle: AMASS stores gender as an object/bytes scalar
            return {k: f[k] for k in f.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, pickle.UnpicklingError) as exc:
        raise InputError(f"not a readable .npz file ({type(exc).__name__}: {exc})", path) from None


def read_amass(path: str | Path, body_model_dir=None, height_m: float | None = None, data: dict | None = None):
    """One AMASS clip → [HumanMotion]. ``*_stagei.npz`` (shape only) files are refused."""
    from wmlabel.motion import HumanMotion  # noqa: F401  (type of the result)

    path = Path(path)
    d = load_npz(path) if data is None else data
    if path.name.endswith("_stagei.npz") or ("trans" not in d and "betas" in d and "poses" not in d and "pose_body" not in d):
        raise InputError("is an AMASS shape-only (stagei) file with no motion; give the matching *_stageii.npz", path)
    if "trans" not in d:
        raise InputError(f"AMASS file without 'trans' (keys: {', '.join(sorted(d))})", path)
    trans = np.asarray(d["trans"], dtype=np.float64)
    fps = d.get("mocap_framerate", d.get("mocap_frame_rate"))
    if fps is None:
        raise InputError("AMASS file without 'mocap_framerate' / 'mocap_frame_rate'", path)
    fps = float(_scalar(fps))
    if "poses" in d:
        poses = np.asarray(d["poses"], dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] not in _POSE_WIDTH:
            raise InputError(f"'poses' has shape {poses.shape}, expected (N, 72 | 156 | 165)", path)
        model_type = _POSE_WIDTH[poses.shape[1]]
        root = poses[:, :3]
        body = poses[:, 3:72] if model_type == "smpl" else poses[:, 3:66]
    elif "pose_body" in d and "root_orient" in d:
        model_type = "smplx"
        root = np.asarray(d["root_orient"], dtype=np.float64).reshape(-1, 3)
        body = np.asarray(d["pose_body"], dtype=np.float64).reshape(len(root), -1)
        if body.shape[1] != 63:
            raise InputError(f"'pose_body' has {body.shape[1]} values per frame, expected 63", path)
    else:
        raise InputError(f"AMASS file with neither 'poses' nor 'pose_body'/'root_orient' (keys: {', '.join(sorted(d))})", path)
    if d.get("surface_model_type") is not None:
        model_type = {"smplh": "smplh", "smplx": "smplx", "smpl": "smpl"}.get(_text(d["surface_model_type"]), model_type)
    if len(root) != len(trans) or len(root) < 1:
        raise InputError(f"pose and trans disagree on the frame count ({len(root)} vs {len(trans)})", path)
    if not (np.isfinite(root).all() and np.isfinite(body).all() and np.isfinite(trans).all()) or not np.isfinite(fps) or fps <= 0:
        raise InputError("non-finite pose, translation or frame rate", path)
    gender = _text(d.get("gender"))
    betas = np.asarray(d["betas"], dtype=np.float64).reshape(-1) if "betas" in d else None
    skel = choose_skeleton(model_type, gender, betas, body_model_dir, height_m)
    # AMASS's floor is z = 0 for the real body; with the neutral skeleton the legs differ, so re-find it.
    floor = 0.0 if skel.source != "neutral" else "stance"
    md = {"source": source_record(path, f"amass_{model_type}"), "ingest": {"model_type": model_type, "gender": gender, "betas": None if betas is None else betas.tolist(), "source_fps": fps}}
    return [human_motion_from_smpl(root, body, trans, fps, clip_id_for(path), skel, y_up=False, floor=floor, metadata=md)]
