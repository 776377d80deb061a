"""A demo clip in SMPL parameters (AMASS layout) and its deterministic ``.npz`` file."""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class SmplClip:
    """SMPL parameters of one clip, AMASS layout (world Z-up)."""

    clip_id: str
    fps: float
    poses: np.ndarray  # (T, 72) axis-angle: root + 23 body joints
    trans: np.ndarray  # (T, 3) m
    betas: np.ndarray = field(default_factory=lambda: np.zeros(10))
    gender: str = "neutral"
    provenance: dict = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return len(self.poses)


def provenance(task: str, params: dict) -> dict:
    from wmlabel import __version__

    return {"synthetic": True, "generator": "wmlabel.demo", "task": task, "params": params, "version": __version__}


def npz_bytes(clip: SmplClip) -> bytes:
    """The clip as an AMASS-style ``.npz``, byte-for-byte deterministic (fixed zip timestamps), so
    regenerating an unchanged demo leaves its content hash — and the pipeline's skip — intact."""
    arrays = {
        "poses": np.asarray(clip.poses, dtype=np.float64),
        "trans": np.asarray(clip.trans, dtype=np.float64),
        "betas": np.asarray(clip.betas, dtype=np.float64),
        "gender": np.array(clip.gender),
        "mocap_framerate": np.array(float(clip.fps)),
        "provenance": np.array(json.dumps(clip.provenance, sort_keys=True)),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            data = io.BytesIO()
            np.lib.format.write_array(data, arr, allow_pickle=False)
            zf.writestr(info, data.getvalue())
    return buf.getvalue()


def write_clip(clip: SmplClip, path: str | Path) -> Path:
    """Write the ``.npz`` atomically; an identical existing file is left untouched."""
    from wmlabel.dataset import atomic_write_bytes

    path = Path(path)
    data = npz_bytes(clip)
    if not (path.is_file() and path.read_bytes() == data):
        atomic_write_bytes(path, data)
    return path
