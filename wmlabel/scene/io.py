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
    raise InputError(f"scene spec '{spec}' is neither a preset ({', '.join(PRESETS)}) nor an existing scene or mesh file")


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
        raise InputError(f"not a valid scene file ({type(exc).__name__}: {str(exc).splitlines()[0][:160]})", path) from None
    if not isinstance(raw, dict):
        raise InputError("a scene file must hold a table/object", path)
    boxes = raw.get("boxes", [])
    if not isinstance(boxes, list) or not all(isinstance(b, dict) for b in boxes):
        raise InputError("'boxes' must be a list of tables", path)
    try:
        scene = Scene.from_dict(raw)
    except InputError as exc:
        raise InputError(exc.problem, path) from None
    if not math.isfinite(scene.friction) or scene.friction < 0:
        raise InputError(f"friction must be >= 0, got {scene.friction}", path)
    if not scene.source:
        scene.source = {"file": str(path)}
    return scene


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
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items() if x is not None) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def scene_to_toml(scene: Scene) -> str:
    d = scene.to_dict()
    lines = ["# weightless scene: boxes (centre, half sizes, wxyz orientation) in metres; Z up.",
             f"name = {_toml_value(d['name'])}", f"frame = {_toml_value(d['frame'])}", f"ground = {_toml_value(d['ground'])}", f"friction = {_toml_value(float(d['friction']))}"]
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
