"""Scene files and ``--scene`` specs.

A spec is one of:

- a preset with parameters: ``chair``, ``chair:seat_height_m=0.3``, ``bed:incline_deg=45``,
  ``wall:distance_m=0.35,side=left``, ``flat``;
- a scene file: ``.toml`` or ``.json`` with the fields of :meth:`Scene.to_dict` (``name``, ``frame``,
  ``ground``, ``friction``, ``boxes = [{name, center_m, half_size_m, quat_wxyz, kind}]``);
- a mesh file: ``.obj``, ``.ply``, ``.glb``, ``.gltf``, ``.stl`` — one oriented box per connected
  component (:mod:`wmlabel.scene.mesh`); options after a ``:`` as for presets
  (``room.obj:up=y,frame=human``).

Scene files are in the robot frame unless they say ``frame = "human"``.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from wmlabel.errors import InputError
from wmlabel.scene.model import Scene
from wmlabel.scene.presets import PRESETS, preset

MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
FILE_SUFFIXES = (".toml", ".json")


def _value(text: str):
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        v = float(t)
    except ValueError:
        return t
    return v


def parse_params(text: str, spec: str) -> dict:
    """``a=1,b=x`` → ``{"a": 1.0, "b": "x"}``."""
    out: dict = {}
    if not text.strip():
        return out
    for item in text.split(","):
        if "=" not in item:
            raise InputError(f"scene spec '{spec}': parameter '{item}' is not name=value")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise InputError(f"scene spec '{spec}': empty parameter name")
        out[k] = _value(v)
    return out


def load_scene(spec_or_path: str | Path) -> Scene:
    """A scene from a preset spec, a scene file or a mesh file (see the module docstring)."""
    spec = str(spec_or_path).strip()
    if not spec:
        raise InputError("empty scene spec (use a preset such as 'chair:seat_height_m=0.25', 'flat', or a file)")
    path = Path(spec)
    if path.suffix.lower() in FILE_SUFFIXES + MESH_SUFFIXES or path.exists():
        return _load_file(path, {})
    head, _, tail = spec.partition(":")
    hp = Path(head)
    if hp.suffix.lower() in FILE_SUFFIXES + MESH_SUFFIXES:
        return _load_file(hp, parse_params(tail, spec))
    if head in PRESETS:
        return preset(head, **parse_params(tail, spec))
    raise InputError(
        f"scene spec '{spec}' is neither a preset ({', '.join(PRESETS)}) nor an existing scene or mesh file"
    )


def _load_file(path: Path, options: dict) -> Scene:
    if not path.is_file():
        raise InputError("scene file not found", path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        from wmlabel.scene.mesh import scene_from_mesh

        return scene_from_mesh(path, **options)
    if options:
        raise InputError(f"options {sorted(options)} apply to mesh files only", path)
    try:
        text = path.read_text()
        raw = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(
            f"not a valid scene file ({type(exc).__name__}: {str(exc).splitlines()[0][:160]})", path
        ) from None
    check_scene_fields(raw, path)
    try:
        scene = Scene.from_dict(raw)
    except InputError as exc:
        raise InputError(exc.problem, path) from None
    if not math.isfinite(scene.friction) or scene.friction < 0:
        raise InputError(f"friction must be >= 0, got {scene.friction}", path)
    if not scene.source:
        scene.source = {"file": str(path)}
    return scene


_SCENE_FIELDS = {"name": str, "frame": str, "ground": bool, "friction": "number", "source": dict, "boxes": list}
_BOX_FIELDS = {"name": str, "kind": str, "center_m": 3, "half_size_m": 3, "quat_wxyz": 4, "evidence": dict}
_BOX_REQUIRED = ("name", "center_m", "half_size_m")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type_problem(value, want) -> str | None:
    """Why ``value`` is not of the wanted kind: a type, "number", or a vector length."""
    if want == "number":
        return None if _is_number(value) else "must be a number"
    if isinstance(want, int):
        ok = isinstance(value, list) and len(value) == want and all(_is_number(x) for x in value)
        return None if ok else f"must be a list of {want} numbers"
    if want is bool:
        return None if isinstance(value, bool) else "must be true or false"
    names = {str: "text", dict: "a table", list: "a list of tables"}
    return None if isinstance(value, want) else f"must be {names[want]}"


def check_scene_fields(raw, path: Path) -> None:
    """A scene file's fields have the types :meth:`Scene.from_dict` expects; InputError naming the
    file, the box and the field (with the valid field names for an unknown one) otherwise."""
    if not isinstance(raw, dict):
        raise InputError("a scene file must hold a table/object", path)
    unknown = sorted(set(raw) - set(_SCENE_FIELDS))
    if unknown:
        raise InputError(f"unknown scene field(s) {unknown} (valid: {', '.join(_SCENE_FIELDS)})", path)
    for key, want in _SCENE_FIELDS.items():
        problem = None if key not in raw else _type_problem(raw[key], want)
        if problem:
            raise InputError(f"'{key}' {problem}, got {raw[key]!r}", path)
    for i, box in enumerate(raw.get("boxes", [])):
        if not isinstance(box, dict):
            raise InputError(f"'boxes' must be a list of tables; entry {i} is {box!r}", path)
        label = f"box '{box['name']}'" if isinstance(box.get("name"), str) else f"box {i}"
        unknown = sorted(set(box) - set(_BOX_FIELDS))
        missing = [k for k in _BOX_REQUIRED if k not in box]
        if unknown or missing:
            what = f"unknown field(s) {unknown}" if unknown else f"lacks {missing}"
            raise InputError(
                f"{label}: {what} (valid: {', '.join(_BOX_FIELDS)}; required: {', '.join(_BOX_REQUIRED)})", path
            )
        for key, value in box.items():
            problem = None if key == "evidence" and value is None else _type_problem(value, _BOX_FIELDS[key])
            if problem:
                raise InputError(f"{label}: {key} {problem}, got {value!r}", path)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return (
            "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items() if x is not None) + " }"
        )
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def scene_to_toml(scene: Scene) -> str:
    d = scene.to_dict()
    lines = [
        "# weightless scene: boxes (centre, half sizes, wxyz orientation) in metres; Z up.",
        f"name = {_toml_value(d['name'])}",
        f"frame = {_toml_value(d['frame'])}",
        f"ground = {_toml_value(d['ground'])}",
        f"friction = {_toml_value(float(d['friction']))}",
    ]
    if d["source"]:
        lines.append(f"source = {_toml_value(d['source'])}")
    for b in d["boxes"]:
        lines.append("")
        lines.append("[[boxes]]")
        for k in ("name", "kind", "center_m", "half_size_m", "quat_wxyz"):
            lines.append(f"{k} = {_toml_value(b[k])}")
        if b.get("evidence"):
            lines.append(f"evidence = {_toml_value(b['evidence'])}")
    return "\n".join(lines) + "\n"


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` as TOML (``.toml``) or JSON (``.json``), atomically."""
    from wmlabel.dataset import atomic_write_text

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps(scene.to_dict(), indent=2) + "\n"
    elif suffix == ".toml":
        text = scene_to_toml(scene)
    else:
        raise InputError("scene files are .toml or .json", path)
    atomic_write_text(path, text)
    return path
