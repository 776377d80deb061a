"""AMASS ``.npz`` reader: SMPL (72 pose values), SMPL-H (156), SMPL-X (165, or ``pose_body`` /
``root_orient`` layout). World Z-up, the root rotation already holding SMPL's y-up → z-up turn.

The file is read without pickle (:func:`wmlabel.safe_load.load_npz`). AMASS stores ``gender`` as a
unicode or bytes array, which loads as plain data; a ``gender`` held as a Python object is not
unpickled: the subject is read as of unknown gender (the neutral model), with a warning. Other
object fields the reader does not use (e.g. MoSh's ``markers_latent_vids``) are left unread, with a
warning; an object array in a field it needs is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.bodymodel import choose_skeleton
from wmlabel.ingest.common import clip_id_for, float_array, source_record
from wmlabel.ingest.skeleton import human_motion_from_smpl
from wmlabel.log import warn
from wmlabel.safe_load import load_npz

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


# fields the reader uses; an object (pickled) array in any of them refuses the file
_USED = (
    "trans",
    "poses",
    "pose_body",
    "root_orient",
    "mocap_framerate",
    "mocap_frame_rate",
    "betas",
    "surface_model_type",
)


def load_amass_npz(path: Path) -> dict:
    """The plain fields of an AMASS file (never unpickling anything), gender read as described above."""
    d, dropped = load_npz(path, plain_fields=_USED)
    if "gender" in dropped:
        warn(
            f"{path}: 'gender' is stored as a Python object, not text; not unpickled, gender read as unknown (neutral)"
        )
        d["gender"] = np.array("neutral")
    others = [k for k in dropped if k != "gender"]
    if others:
        warn(f"{path}: field(s) {others} hold Python objects; not unpickled, not used")
    return d


def _rate(d: dict, path: Path) -> float:
    value = d.get("mocap_framerate", d.get("mocap_frame_rate"))
    if value is None:
        raise InputError("AMASS file without 'mocap_framerate' / 'mocap_frame_rate'", path)
    rate = float_array(value, "mocap_framerate", path).reshape(-1)
    if rate.size != 1 or not np.isfinite(rate[0]) or rate[0] <= 0:
        raise InputError(f"field 'mocap_framerate' must be one positive number, got {rate.tolist()[:4]}", path)
    return float(rate[0])


def _pose(d: dict, path: Path) -> tuple[str, np.ndarray, np.ndarray]:
    """(model type, (N, 3) root axis-angle, (N, 63 | 69) body axis-angle) from either AMASS layout."""
    if "poses" in d:
        poses = float_array(d["poses"], "poses", path)
        if poses.ndim != 2 or poses.shape[1] not in _POSE_WIDTH:
            raise InputError(f"'poses' has shape {poses.shape}, expected (N, 72 | 156 | 165)", path)
        model_type = _POSE_WIDTH[poses.shape[1]]
        return model_type, poses[:, :3], poses[:, 3:72] if model_type == "smpl" else poses[:, 3:66]
    if "pose_body" in d and "root_orient" in d:
        root = float_array(d["root_orient"], "root_orient", path, width=3)
        body = float_array(d["pose_body"], "pose_body", path, width=63)
        if len(body) != len(root):
            raise InputError(
                f"'pose_body' and 'root_orient' disagree on the frame count ({len(body)} vs {len(root)})", path
            )
        return "smplx", root, body
    raise InputError(
        f"AMASS file with neither 'poses' nor 'pose_body'/'root_orient' (keys: {', '.join(sorted(d))})", path
    )


_MOTION_FIELDS = ("trans", "poses", "pose_body", "root_orient")


def non_motion_reason(path: str | Path) -> str | None:
    """Why an ``.npz`` holds no motion (an AMASS subject's ``shape.npz``: betas and gender only, or a MoSh
    ``*_stagei.npz``), or None for a motion file or one that cannot be listed (its reader reports that).

    Only the archive's member names are read, never its data."""
    import zipfile

    path = Path(path)
    if path.suffix.lower() != ".npz":
        return None
    if path.name.endswith("_stagei.npz"):
        return "AMASS shape-only (stagei) file, no motion"
    try:
        with zipfile.ZipFile(path) as z:
            keys = {n[:-4] if n.endswith(".npy") else n for n in z.namelist()}
    except (OSError, zipfile.BadZipFile):
        return None
    if "betas" in keys and not keys & set(_MOTION_FIELDS):
        return f"AMASS shape file ({', '.join(sorted(keys))}), no motion"
    return None


def read_amass(path: str | Path, body_model_dir=None, height_m: float | None = None):
    """One AMASS clip → [HumanMotion]. ``*_stagei.npz`` (shape only) files are refused."""
    path = Path(path)
    d = load_amass_npz(path)
    if path.name.endswith("_stagei.npz") or (
        "trans" not in d and "betas" in d and "poses" not in d and "pose_body" not in d
    ):
        raise InputError("is an AMASS shape-only (stagei) file with no motion; give the matching *_stageii.npz", path)
    if "trans" not in d:
        raise InputError(f"AMASS file without 'trans' (keys: {', '.join(sorted(d))})", path)
    trans = float_array(d["trans"], "trans", path, width=3)
    fps = _rate(d, path)
    model_type, root, body = _pose(d, path)
    if d.get("surface_model_type") is not None:
        model_type = {"smplh": "smplh", "smplx": "smplx", "smpl": "smpl"}.get(
            _text(d["surface_model_type"]), model_type
        )
    if len(root) == 0 or len(trans) == 0:
        raise InputError(f"has 0 frames ('trans' has {len(trans)}, the pose {len(root)})", path)
    if len(root) != len(trans):
        raise InputError(f"pose and trans disagree on the frame count ({len(root)} vs {len(trans)})", path)
    if not (np.isfinite(root).all() and np.isfinite(body).all() and np.isfinite(trans).all()):
        raise InputError("non-finite pose or translation", path)
    gender = _text(d.get("gender"))
    betas = float_array(d["betas"], "betas", path).reshape(-1) if "betas" in d else None
    skel = choose_skeleton(model_type, gender, betas, body_model_dir, height_m)
    # AMASS's floor is z = 0 for the real body; with the neutral skeleton the legs differ, so re-find it.
    floor = 0.0 if skel.source != "neutral" else "stance"
    md = {
        "source": source_record(path, f"amass_{model_type}"),
        "ingest": {
            "model_type": model_type,
            "gender": gender,
            "betas": None if betas is None else betas.tolist(),
            "source_fps": fps,
        },
    }
    return [
        human_motion_from_smpl(root, body, trans, fps, clip_id_for(path), skel, y_up=False, floor=floor, metadata=md)
    ]
