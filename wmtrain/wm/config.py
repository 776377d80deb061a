"""Configuration of a WM training run: one flat dataclass, loadable from TOML, paper values as defaults.

TOML files may be flat (``learning_rate = 1e-4``) or grouped in any tables (``[optim]
learning_rate = 1e-4``): the tables are only for reading convenience, keys are the field names.
Unknown keys are an error (a typo must not silently train with a default).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from wmlabel.configio import config_from_dict
from wmlabel.errors import InputError
from wmlabel.tomlfile import read_toml


@dataclass
class WMConfig:
    # --- data (timesteps are 50 Hz control steps; the trainer resamples other rates) ---
    timestep_hz: float = 50.0  # the paper's control rate; Δt and the window are counted in these steps
    history_frames: int = 4  # paper table: 4 historical steps
    future_frames: int = 5  # paper: horizon l = 5
    max_future_offset_frames: int = 5  # t̃: δ ~ U{-t̃..t̃} (not given by the paper; 0.1 s)
    future_offset_per: str = "step"  # "step": δ drawn per sample (timestep); "clip": once per clip and epoch
    interval_shift_frames: int = 20  # paper: Δt = 20 timesteps (0.4 s), start/end shifted per clip per epoch
    val_fraction: float = 0.2  # share of clips held out for validation (split by clip, seeded)
    val_clips: list[str] = field(default_factory=list)  # validation clip_ids named explicitly (overrides val_fraction)
    stratify_by: str = "scene"  # "scene": split within each scene kind (chair / bed / wall ...); "none": plain split
    # --- model (paper table; hidden [256, 256, 64] read as 2 LSTM layers of 256, then FC 64) ---
    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256, 64])
    lstm_layers: int = 2  # how many of hidden_sizes are LSTM layers (the rest are fully connected)
    dropout: float = 0.1  # paper table
    # --- loss ---
    smoothness_weight: float = 0.1  # λ (paper: "λ > 0", value not given)
    # --- optimisation (paper table: Adam, lr 1e-4, batch 64 sequences) ---
    optimizer: str = "adam"
    learning_rate: float = 1e-4
    batch_sequences: int = 64
    sequence_frames: int = 100  # truncated-sequence length for training (2 s at 50 Hz)
    sequences_per_epoch: int = 1024  # sequences drawn per epoch (random starts); 0 = one pass over the training frames
    epochs: int = 60
    grad_clip_norm: float = 1.0  # 0 disables
    weight_decay: float = 0.0
    # --- run ---
    seed: int = 0
    device: str = "cpu"
    select_best_by: str = "interval_iou"  # "interval_iou" (higher is better) or "val_loss" (lower)
    tensorboard: bool = False
    num_threads: int = 0  # torch CPU threads while training; 0 = auto (cpu_count // 4, at least 1: see docs/wm.md)
    plot_clips: int = 4  # PNGs of predicted vs target w for this many validation clips at the end

    def __post_init__(self) -> None:
        bad_types = _type_problems(self)
        if bad_types:  # range checks below assume the right types
            raise InputError("invalid WM config: " + "; ".join(bad_types))
        problems = []
        if not 1 <= self.lstm_layers <= len(self.hidden_sizes):
            problems.append(
                f"lstm_layers must be 1..{len(self.hidden_sizes)} (len(hidden_sizes)), got {self.lstm_layers}"
            )
        if self.history_frames < 0 or self.future_frames < 1:
            problems.append("history_frames must be >= 0 and future_frames >= 1")
        if min(self.hidden_sizes, default=0) < 1:
            problems.append("hidden_sizes must be positive")
        if not 0.0 <= self.dropout < 1.0:
            problems.append(f"dropout must be in [0, 1), got {self.dropout}")
        if not 0.0 <= self.val_fraction < 1.0:
            problems.append(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        for name, low, strict in (
            ("sequence_frames", 2, False),
            ("batch_sequences", 1, False),
            ("epochs", 0, False),
            ("learning_rate", 0.0, True),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and (value > low if strict else value >= low)):
                problems.append(f"{name} must be {'>' if strict else '>='} {low}, got {value}")
        if self.smoothness_weight < 0:
            problems.append("smoothness_weight must be >= 0")
        if self.future_offset_per not in ("step", "clip"):
            problems.append(f"future_offset_per must be 'step' or 'clip', got {self.future_offset_per!r}")
        if self.stratify_by not in ("scene", "none"):
            problems.append(f"stratify_by must be 'scene' or 'none', got {self.stratify_by!r}")
        if self.select_best_by not in ("interval_iou", "val_loss"):
            problems.append(f"select_best_by must be 'interval_iou' or 'val_loss', got {self.select_best_by!r}")
        if self.optimizer.lower() not in ("adam", "adamw"):
            problems.append(f"optimizer must be 'adam' or 'adamw', got {self.optimizer!r}")
        if not (math.isfinite(self.timestep_hz) and self.timestep_hz > 0):
            problems.append("timestep_hz must be positive")
        if problems:
            raise InputError("invalid WM config: " + "; ".join(problems))

    @property
    def window_frames(self) -> int:
        return self.history_frames + 1 + self.future_frames

    def window_spec(self):
        from wmtrain.windows import WindowSpec

        return WindowSpec(self.history_frames, self.future_frames, self.max_future_offset_frames)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def replace(self, **changes: Any) -> WMConfig:
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: str | Path | None = None) -> WMConfig:
        """From a flat or grouped mapping (a TOML file, a checkpoint's ``config``): tables are flattened, then
        :func:`wmlabel.configio.config_from_dict` refuses unknown keys naming ``path`` and the key."""
        return config_from_dict(cls, _flatten(data), path=path, where="WM config")

    @classmethod
    def from_toml(cls, path: str | Path) -> WMConfig:
        path = Path(path)
        return cls.from_dict(read_toml(path, "config file"), path)

    def to_toml(self) -> str:
        import tomli_w

        return "# resolved WM training config (wmtrain fit)\n" + tomli_w.dumps(self.to_dict())


def _type_problems(cfg: WMConfig) -> list[str]:
    """One message per field whose value is not of its declared type (ints are accepted for floats, which
    must be finite; bools are not ints); float fields are converted to float in place."""
    problems = []
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if isinstance(v, tuple):
            v = list(v)
            setattr(cfg, f.name, v)
        if f.type == "float":
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                problems.append(f"{f.name} must be a number, got {v!r}")
            elif not math.isfinite(v):
                problems.append(f"{f.name} must be finite, got {v!r}")
            else:
                setattr(cfg, f.name, float(v))
        elif f.type == "int" and (isinstance(v, bool) or not isinstance(v, int)):
            problems.append(f"{f.name} must be an integer, got {v!r}")
        elif f.type == "str" and not isinstance(v, str):
            problems.append(f"{f.name} must be a string, got {v!r}")
        elif f.type == "bool" and not isinstance(v, bool):
            problems.append(f"{f.name} must be true or false, got {v!r}")
        elif f.type.startswith("list[") and not (
            isinstance(v, list)
            and all(isinstance(x, str if f.type == "list[str]" else int) and not isinstance(x, bool) for x in v)
        ):
            kind = "strings" if f.type == "list[str]" else "integers"
            problems.append(f"{f.name} must be a list of {kind}, got {v!r}")
    return problems


def resolve_device(name: str):
    """``torch.device`` of a ``cpu`` / ``cuda[:N]`` name; InputError for another name or a missing GPU."""
    import torch

    if name.startswith("cuda") and not torch.cuda.is_available():
        raise InputError(f"device '{name}' requested but CUDA is not available (torch {torch.__version__})")
    if name not in ("cpu",) and not name.startswith("cuda"):
        raise InputError(f"device must be 'cpu' or 'cuda[:N]', got '{name}'")
    return torch.device(name)


def _flatten(data: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, dict):
            out.update(_flatten(v))
        else:
            out[k] = v
    return out
