"""Settings dataclasses ↔ plain dicts (TOML tables, JSON metadata), one way for every ``*Config``.

:func:`config_from_dict` builds a dataclass from a mapping: nested dataclass fields from nested tables, lists into
tuple fields; a key the dataclass does not have is refused with one line naming the file (when there is one) and the
key, never dropped silently. :func:`config_to_dict` is the inverse (tuples become lists, so the result is TOML/JSON).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from wmlabel.errors import InputError

T = TypeVar("T")


def _field_types(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # an annotation that cannot be resolved: convert that class's fields as given
        return {}


def _is_tuple_type(tp: Any) -> bool:
    """True for ``tuple[...]`` and ``tuple[...] | None``."""
    if typing.get_origin(tp) is tuple or tp is tuple:
        return True
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return any(_is_tuple_type(a) for a in typing.get_args(tp))
    return False


def _is_text_type(tp: Any) -> bool:
    """True for ``str`` and ``str | None`` (a text field: a number or a list there is a mistake in the file)."""
    if tp is str:
        return True
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return set(typing.get_args(tp)) == {str, type(None)}
    return False


def _allows_none(tp: Any) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in typing.get_args(tp)


def _dataclass_type(tp: Any) -> type | None:
    """The dataclass in ``tp`` (``Cfg`` or ``Cfg | None``), else None."""
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return tp
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        for a in typing.get_args(tp):
            if isinstance(a, type) and dataclasses.is_dataclass(a):
                return a
    return None


def config_from_dict(cls: type[T], data: Mapping[str, Any], *, path: str | Path | None = None, where: str = "") -> T:
    """``cls(**data)`` for a dataclass ``cls``, checked: unknown keys are an :class:`InputError`
    ("unknown key 'k' in [where] (known: ...)", naming ``path``), nested tables build nested dataclass fields,
    lists fill tuple-typed fields, and a value the dataclass refuses (``TypeError`` / ``ValueError`` from its
    checks) becomes an :class:`InputError` too."""
    if not isinstance(data, Mapping):
        raise InputError(f"[{where or cls.__name__}] must be a table, got {type(data).__name__}", path)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    label = where or cls.__name__
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"unknown key '{unknown[0]}' in [{label}] (known: {', '.join(sorted(names))})", path)
    hints = _field_types(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        tp = hints.get(key)
        sub = _dataclass_type(tp)
        if sub is not None and isinstance(value, Mapping):
            value = config_from_dict(sub, value, path=path, where=f"{label}.{key}")
        elif _is_tuple_type(tp) and isinstance(value, list):
            value = tuple(value)
        elif _is_text_type(tp) and not (isinstance(value, str) or (value is None and _allows_none(tp))):
            raise InputError(f"[{label}] {key} must be a string, got {type(value).__name__} {value!r}", path)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except InputError as exc:
        if exc.path is None and path is not None:
            raise InputError(exc.problem, path) from None
        raise
    except (TypeError, ValueError) as exc:
        raise InputError(f"[{label}]: {exc}", path) from None


def config_to_dict(obj: Any) -> dict[str, Any]:
    """A dataclass as a plain dict: nested dataclasses as dicts, tuples as lists (TOML- and JSON-ready)."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(obj)


__all__ = ["config_from_dict", "config_to_dict"]
