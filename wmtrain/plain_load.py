"""Reading ``torch.save`` files from elsewhere as plain data only: tensors, numbers, strings, lists, dicts.

``torch.load(weights_only=True)`` refuses any other pickled object (a class, a function such as ``exec``), so
a crafted checkpoint cannot run code when it is read; the refusal becomes one ``InputError`` line naming the
file and what the unpickler met.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import torch

from wmlabel.errors import InputError


def load_plain(path: str | Path, what: str, device: str = "cpu"):
    """The contents of the ``torch.save`` file ``path`` (a ``what``, for the message), read as plain data."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} not found", path)
    try:
        with warnings.catch_warnings():
            # a bare pickle (not torch.save's zip) makes torch note its pickle protocol; it is read or refused alike
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            return torch.load(str(path), map_location=device, weights_only=True)
    except Exception as exc:  # UnpicklingError for objects outside the plain-data set, RuntimeError for other files
        raise InputError(f"refused: not a plain-data {what} ({_reason(exc)[:160]})", path) from None


def _reason(exc: Exception) -> str:
    """The unpickler's own reason from torch's long message ("Unsupported global: GLOBAL exec ...")."""
    text = str(exc)
    _, found, rest = text.partition("WeightsUnpickler error:")
    lines = [ln.strip() for ln in (rest if found else text).splitlines() if ln.strip()]
    return lines[0].split(" Please use")[0] if lines else type(exc).__name__
