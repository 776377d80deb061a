"""WM checkpoints: one ``torch.save`` dict with the weights, the normalisation, the config and the joints.

Keys: ``format`` ("wmtrain.wm/1"), ``config`` (WMConfig as dict), ``model_state``, ``optimizer_state``,
``epoch`` (completed epochs), ``robot``, ``joint_names``, ``timestep_hz``, ``split`` ({train, val}),
``best`` ({epoch, score, metrics}), ``version``. The normalisation statistics are model buffers
(``q_mean``, ``q_std``, rad). Everything is plain data (tensors, numbers, strings, lists, dicts): files are
read with ``weights_only=True``, so a crafted checkpoint is refused instead of running code. Files are
written atomically.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import torch

from wmlabel.dataset import atomic_write_bytes
from wmlabel.errors import InputError
from wmlabel.safe_load import load_torch
from wmtrain.state_check import check_state_dict, require_fields
from wmtrain.wm.config import WMConfig
from wmtrain.wm.model import WMNet, build_model

FORMAT = "wmtrain.wm/1"


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    buf = io.BytesIO()
    torch.save({"format": FORMAT, **payload}, buf)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


#: the entries every WM checkpoint holds, and their kinds (see the module docstring)
REQUIRED = {
    "config": "dict",
    "model_state": "dict",
    "robot": "str",
    "joint_names": "list",
    "timestep_hz": "number",
    "epoch": "int",
}


def read_checkpoint(path: str | Path) -> dict:
    """A WM checkpoint read safely, its entries checked (:data:`REQUIRED`); InputError naming the file otherwise."""
    ckpt = load_torch(path, what="WM checkpoint")
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else None
        raise InputError(f"not a WM checkpoint (format {found!r}, expected {FORMAT})", path)
    require_fields(ckpt, REQUIRED, path, "WM checkpoint")
    if not ckpt["joint_names"] or not all(isinstance(n, str) for n in ckpt["joint_names"]):
        raise InputError("WM checkpoint 'joint_names' is not a list of joint names", path)
    if not ckpt["timestep_hz"] > 0:
        raise InputError(f"WM checkpoint 'timestep_hz' must be positive, got {ckpt['timestep_hz']!r}", path)
    return ckpt


def made_for(ckpt: dict) -> str:
    """What a (checked) WM checkpoint was trained for, in words."""
    return f"robot '{ckpt['robot']}' with {len(ckpt['joint_names'])} joints"


@dataclass
class WMBundle:
    """A trained WM network ready for inference (eval mode) and what is needed to feed it."""

    model: WMNet
    config: WMConfig
    robot: str
    joint_names: list[str]
    timestep_hz: float
    path: Path | None
    epoch: int

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def window_spec(self):
        return self.config.window_spec()


def load_bundle(path: str | Path, device: str = "cpu") -> WMBundle:
    """Load a checkpoint (``best.pt`` or ``last.pt``) as an eval-mode model on ``device``."""
    ckpt = read_checkpoint(path)
    config = WMConfig.from_dict(ckpt["config"], path)
    model = build_model(config, len(ckpt["joint_names"]))
    check_state_dict(
        model, ckpt["model_state"], path, what="model_state", context=f"checkpoint made for {made_for(ckpt)}"
    )
    model.load_state_dict(ckpt["model_state"])
    model.eval().to(device)
    return WMBundle(
        model=model,
        config=config,
        robot=ckpt["robot"],
        joint_names=list(ckpt["joint_names"]),
        timestep_hz=float(ckpt["timestep_hz"]),
        path=Path(path),
        epoch=int(ckpt["epoch"]),
    )
