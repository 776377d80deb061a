"""Checkpoint contents checked before they reach a network: one validator for WM and policy checkpoints.

A checkpoint read with ``weights_only=True`` (:func:`wmlabel.safe_load.load_torch`) holds only plain data, but that
data may still be the wrong data: a key missing, a value of another type, a tensor of another shape (a checkpoint
of another robot or another network size). Each is an :class:`~wmlabel.errors.InputError` naming the file, the key
or tensor, and what the checkpoint was made for, instead of a ``KeyError`` or a torch ``size mismatch``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from wmlabel.errors import InputError

#: what :func:`require_fields` accepts for each kind name
_KINDS = {
    "dict": (dict,),
    "str": (str,),
    "int": (int,),
    "number": (int, float),
    "list": (list, tuple),
}


def require_fields(doc: Mapping, fields: Mapping[str, str], path: str | Path, what: str) -> None:
    """Every ``fields`` key (name → "dict" | "str" | "int" | "number" | "list") is in ``doc`` with that kind;
    ``what`` ("WM checkpoint") starts the message, when the file's name does not say it already."""
    lead = f"{what} " if what else ""
    for key, kind in fields.items():
        if key not in doc:
            raise InputError(f"{lead}has no '{key}'", path)
        value = doc[key]
        if isinstance(value, bool) or not isinstance(value, _KINDS[kind]):
            raise InputError(f"{lead}'{key}' is a {type(value).__name__}, expected a {kind}", path)


def check_state_dict(module, state, path: str | Path, *, what: str, context: str = "") -> None:
    """``state`` fits ``module`` exactly: a dict of tensors with the module's keys, each of the module's shape.

    ``what`` names the entry (``model_state``, ``actor_state_dict``), ``context`` says what the checkpoint was made
    for or what the network here is (``checkpoint made for robot 'g1_23dof' with 23 joints``): both end up in the
    one-line message."""
    import torch

    tail = f" ({context})" if context else ""
    if not isinstance(state, Mapping) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise InputError(f"{what} is not a dict of tensors", path)
    want = module.state_dict()
    missing = [k for k in want if k not in state]
    extra = [k for k in state if k not in want]
    if missing or extra:
        parts = ([f"lacks {_names(missing)}"] if missing else []) + ([f"has unknown {_names(extra)}"] if extra else [])
        raise InputError(f"{what} does not fit the network: {'; '.join(parts)}{tail}", path)
    for key, ref in want.items():
        got = tuple(state[key].shape)
        if got != tuple(ref.shape):
            raise InputError(
                f"{what} does not fit the network: tensor '{key}' has shape {got}, the network needs "
                f"{tuple(ref.shape)}{tail}",
                path,
            )


def network_io(module) -> str:
    """The input and output sizes of an MLP-like module in words, from its first and last 2-D weights (for a
    policy network: its observation and action sizes)."""
    weights = [t for k, t in module.state_dict().items() if k.endswith("weight") and t.ndim == 2]
    if not weights:
        return ""
    return f"this run's network has {weights[0].shape[1]} inputs and {weights[-1].shape[0]} outputs"


def _names(keys: list[str], most: int = 3) -> str:
    shown = ", ".join(f"'{k}'" for k in keys[:most])
    return shown + (f" and {len(keys) - most} more" if len(keys) > most else "")
