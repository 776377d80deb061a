"""Datasets: versioned Arrow schemas, validation, atomic Parquet writes, validated reads.

A stage's output is a directory of Parquet files, one per clip (``<clip_id>.parquet``), which
``pyarrow.dataset``, DuckDB and Polars read as one table. Each file carries the project's JSON
metadata under the schema-metadata key ``weightless`` (see ``docs/datasets.md``).

The schema files in ``schemas/`` are the single source of truth: types are written there as strings
(``fixed_size_list<float32>[K]``) with symbolic sizes resolved from the metadata (K = number of
joints), and every table is checked against them when written and when read.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import re
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from wmlabel.dataset_values import check_time_column
from wmlabel.errors import SchemaError

METADATA_KEY = b"weightless"


def _umask_mode() -> int:
    """The mode a plain ``open()`` would give a new file (mkstemp's temp files are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


SCHEMA_KINDS = ("human_motion", "robot_motion", "labels", "wm_prediction")


def schemas_dir() -> Path:
    """Where the schema JSON files are: the repository's ``schemas/`` or the copy installed in the package."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "schemas", here / "_schemas"):
        if (candidate / "robot_motion.json").is_file():
            return candidate
    raise FileNotFoundError("weightless schemas not found (neither ../schemas nor wmlabel/_schemas)")


@dataclass(frozen=True)
class FieldSpec:
    name: str
    type: str
    unit: str | None
    doc: str
    frame: str | None = None
    optional: bool = False  # a column added in a minor version: files of an earlier minor version may lack it


@dataclass(frozen=True)
class SchemaSpec:
    """A dataset kind as written in ``schemas/<name>.json``."""

    name: str
    version: str
    description: str
    fields: tuple[FieldSpec, ...]
    metadata_required: tuple[str, ...]
    dims: dict[str, str]

    @property
    def major(self) -> int:
        return int(self.version.split(".")[0])

    @property
    def column_names(self) -> list[str]:
        return [f.name for f in self.fields]

    def arrow_schema(self, dims: dict[str, int], metadata: dict | None = None) -> pa.Schema:
        """The concrete Arrow schema for the given sizes (e.g. ``{"K": 23}``)."""
        fields = [pa.field(f.name, parse_type(f.type, dims), nullable=False) for f in self.fields]
        md = {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()} if metadata is not None else None
        return pa.schema(fields, metadata=md)


@functools.cache
def load_schema(name: str) -> SchemaSpec:
    path = schemas_dir() / f"{name}.json"
    if not path.is_file():
        raise SchemaError(f"no schema named '{name}' (known: {', '.join(SCHEMA_KINDS)})")
    raw = json.loads(path.read_text())
    fields: list[FieldSpec] = []
    if "extends" in raw:
        fields.extend(load_schema(raw["extends"]).fields)
    fields.extend(
        FieldSpec(
            name=f["name"],
            type=f["type"],
            unit=f.get("unit"),
            doc=f.get("doc", ""),
            frame=f.get("frame"),
            optional=bool(f.get("optional", False)),
        )
        for f in raw["fields"]
    )
    return SchemaSpec(
        name=raw["name"],
        version=raw["version"],
        description=raw.get("description", ""),
        fields=tuple(fields),
        metadata_required=tuple(raw.get("metadata_required", [])),
        dims=dict(raw.get("dims", {})),
    )


_SCALARS = {
    "string": pa.string(),
    "bool": pa.bool_(),
    "int32": pa.int32(),
    "int64": pa.int64(),
    "float32": pa.float32(),
    "float64": pa.float64(),
}


def parse_type(text: str, dims: dict[str, int]) -> pa.DataType:
    """``fixed_size_list<float32>[K]`` → ``pa.list_(pa.float32(), K)``; ``list<string>`` → ``pa.list_(pa.string())``."""
    text = text.strip()
    if text in _SCALARS:
        return _SCALARS[text]
    m = re.fullmatch(r"fixed_size_list<(.+)>\[(\w+)\]", text)
    if m:
        size_txt = m.group(2)
        size = int(size_txt) if size_txt.isdigit() else dims.get(size_txt)
        if size is None:
            raise SchemaError(f"type '{text}' needs the size '{size_txt}'")
        return pa.list_(parse_type(m.group(1), dims), size)
    m = re.fullmatch(r"list<(.+)>", text)
    if m:
        return pa.list_(parse_type(m.group(1), dims))
    raise SchemaError(f"unknown type '{text}' in a schema file")


def dims_from_metadata(metadata: dict) -> dict[str, int]:
    names = metadata.get("joint_names") or []
    return {"K": len(names), "J": len(names)}


# ---------------------------------------------------------------------------- metadata


def new_metadata(
    kind: str,
    *,
    clip_id: str,
    fps: float,
    joint_names: Iterable[str],
    source: dict,
    robot: str | None = None,
    params: dict | None = None,
    stage_history: list[dict] | None = None,
    **extra: Any,
) -> dict:
    """Metadata for a new file of ``kind``. ``source`` = {file, format, sha256, ...}."""
    spec = load_schema(kind)
    md = {
        "schema": spec.name,
        "schema_version": spec.version,
        "robot": robot,
        "joint_names": list(joint_names),
        "fps": float(fps),
        "clip_id": clip_id,
        "source": dict(source),
        "params": dict(params or {}),
        "stage_history": list(stage_history or []),
    }
    md.update(extra)
    return md


def stage_record(stage: str, params: dict) -> dict:
    """One entry of ``stage_history``: which stage ran, with which parameters, when, with which version."""
    from wmlabel import __version__

    return {
        "stage": stage,
        "version": __version__,
        "params": params,
        "time_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def derive_metadata(parent: dict, kind: str, stage: str, params: dict, **updates: Any) -> dict:
    """Metadata of a stage's output from its input's: keeps provenance, appends the stage to the history."""
    spec = load_schema(kind)
    md = json.loads(json.dumps(parent))  # deep copy of plain JSON
    md.update(schema=spec.name, schema_version=spec.version, params=params)
    md["stage_history"] = list(parent.get("stage_history", [])) + [stage_record(stage, params)]
    md.update(updates)
    return md


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------- validation


def validate_table(table: pa.Table, kind: str, path: str | Path | None = None) -> dict:
    """Check a table against schema ``kind`` and its metadata; return the metadata. Raises SchemaError."""
    spec = load_schema(kind)
    md = decode_metadata(table.schema.metadata, path)
    validate_metadata(md, kind, path)
    expected = spec.arrow_schema(dims_from_metadata(md))
    optional = {f.name for f in spec.fields if f.optional}
    for f in expected:
        idx = table.schema.get_field_index(f.name)
        if idx < 0 and f.name in optional:
            continue
        if idx < 0:
            raise SchemaError(f"column '{f.name}' missing for schema {kind}", path)
        actual = table.schema.field(idx).type
        if not actual.equals(f.type):
            raise SchemaError(f"column '{f.name}' has type {actual}, schema {kind} {spec.version} wants {f.type}", path)
        if table.column(idx).null_count:
            raise SchemaError(f"column '{f.name}' has null values", path)
    check_time_column(table, path)
    return md


def validate_metadata(md: dict, kind: str, path: str | Path | None = None) -> None:
    spec = load_schema(kind)
    if md.get("schema") != kind:
        raise SchemaError(f"is a '{md.get('schema')}' file, expected '{kind}'", path)
    missing = [k for k in spec.metadata_required if k not in md]
    if missing:
        raise SchemaError(f"metadata lacks {missing}", path)
    try:
        major = int(str(md["schema_version"]).split(".")[0])
    except ValueError:
        raise SchemaError(f"schema_version {md['schema_version']!r} is not a version number", path) from None
    if major != spec.major:
        raise SchemaError(
            f"schema version {md['schema_version']} is not readable by this version ({spec.version})", path
        )
    if not md.get("joint_names"):
        raise SchemaError("metadata has no joint_names", path)
    if not isinstance(md["joint_names"], list) or not all(isinstance(n, str) for n in md["joint_names"]):
        raise SchemaError("metadata joint_names is not a list of names", path)
    fps = md["fps"]
    if not _positive_number(fps):
        raise SchemaError(f"fps must be a positive number, got {md['fps']!r}", path)
    _check_metadata_types(md, path)


def _positive_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _check_metadata_types(md: dict, path) -> None:
    """The metadata values every reader relies on have their types: clip_id a name, robot a name (or null),
    and for a human_motion file joint_parents one parent index per joint (-1 for the root) and subject_height_m a
    stature."""
    if not isinstance(md.get("clip_id"), str) or not md["clip_id"]:
        raise SchemaError(f"metadata clip_id must be a non-empty string, got {md.get('clip_id')!r}", path)
    if md.get("robot") is not None and not isinstance(md["robot"], str):
        raise SchemaError(f"metadata robot must be a profile name, got {md['robot']!r}", path)
    if md.get("schema") != "human_motion":  # robot files carry their human source's keys along: not checked
        return
    if "joint_parents" in md:
        parents, n = md["joint_parents"], len(md["joint_names"])
        ok = isinstance(parents, list) and len(parents) == n and all(
            isinstance(p, int) and not isinstance(p, bool) and -1 <= p < n and p != i for i, p in enumerate(parents)
        )
        if not ok:
            raise SchemaError(f"metadata joint_parents must give each of the {n} joints a parent index (-1 for the "
                              f"root), got {str(parents)[:80]}", path)
    if "subject_height_m" in md and not (_positive_number(md["subject_height_m"]) and md["subject_height_m"] < 10):
        raise SchemaError(f"metadata subject_height_m must be a stature in metres, got {md['subject_height_m']!r}",
                          path)


# ---------------------------------------------------------------------------- write / read


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write a file so that it either appears whole or not at all (temp file in the same dir + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def write_table(table: pa.Table, path: str | Path, kind: str) -> Path:
    """Validate ``table`` against ``kind`` and write it atomically as Parquet."""
    path = Path(path)
    validate_table(table, kind, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_table(path: str | Path, kind: str | None = None) -> tuple[pa.Table, dict]:
    """Read one Parquet file and validate it (against ``kind``, or the kind its metadata names)."""
    path = Path(path)
    if path.is_dir():
        raise SchemaError("is a folder, not a Parquet file", path)
    if not path.is_file():
        raise SchemaError("file not found", path)
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises ArrowInvalid / OSError for corrupt files
        raise SchemaError(
            f"not a readable Parquet file ({type(exc).__name__}: {str(exc).splitlines()[0][:160]})", path
        ) from None
    if kind is None:
        kind = decode_metadata(table.schema.metadata, path).get("schema")
        if kind not in SCHEMA_KINDS:
            raise SchemaError("no weightless metadata naming a known schema", path)
    md = validate_table(table, kind, path)
    return table, md


def read_metadata(path: str | Path) -> dict:
    """The weightless metadata of a Parquet file without reading its data."""
    try:
        schema = pq.read_schema(path)
    except Exception as exc:
        raise SchemaError(f"not a readable Parquet file ({type(exc).__name__})", path) from None
    return decode_metadata(schema.metadata, path)


def decode_metadata(schema_metadata: dict | None, path: str | Path | None = None) -> dict:
    """The weightless metadata (a JSON object under ``METADATA_KEY``) of an Arrow schema's metadata: every reader
    of a dataset file decodes it here, so that metadata that is missing, not JSON or not an object is one
    SchemaError naming the file."""
    raw = (schema_metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise SchemaError("no weightless metadata (not written by this toolkit?)", path)
    try:
        md = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SchemaError(f"weightless metadata is not valid JSON ({exc})", path) from None
    except RecursionError:
        raise SchemaError("weightless metadata is not valid JSON (nested too deeply)", path) from None
    if not isinstance(md, dict):
        raise SchemaError(f"weightless metadata is a JSON {type(md).__name__}, not an object", path)
    return md


def iter_parquet_files(paths: Iterable[str | Path]) -> Iterator[Path]:
    """Parquet files named directly or found recursively in directories (sorted, hidden files skipped)."""
    for p in paths:
        p = Path(p)
        if p.is_dir():
            yield from sorted(
                f
                for f in p.rglob("*.parquet")
                if not any(part.startswith((".", "_")) for part in f.relative_to(p).parts)
            )
        elif p.exists():
            yield p
        else:
            raise SchemaError("no such file or directory", p)


def clip_path(out_dir: str | Path, clip_id: str) -> Path:
    """Where a clip's file lives in a dataset directory."""
    safe = re.sub(r"[^A-Za-z0-9_.\-]+", "_", clip_id)
    return Path(out_dir) / f"{safe}.parquet"


def open_dataset(path: str | Path, kind: str | None = None):
    """A ``pyarrow.dataset.Dataset`` over a dataset directory (each file validated first)."""
    import pyarrow.dataset as ds

    files = list(iter_parquet_files([path]))
    if not files:
        raise SchemaError("no Parquet files in the dataset", path)
    for f in files:
        read_metadata(f) if kind is None else validate_metadata(read_metadata(f), kind, f)
    return ds.dataset([str(f) for f in files], format="parquet")


def schema_markdown(kind: str) -> str:
    """A Markdown table of a schema's columns (docs/datasets.md embeds these; a test keeps them in sync)."""
    spec = load_schema(kind)
    lines = [f"### `{spec.name}` (version {spec.version})", "", spec.description, ""]
    if spec.dims:
        lines += ["Sizes: " + "; ".join(f"`{k}` = {v}" for k, v in spec.dims.items()), ""]
    lines += ["| column | type | unit | frame | meaning |", "|---|---|---|---|---|"]
    for f in spec.fields:
        lines.append(f"| `{f.name}` | `{f.type}` | {f.unit or '–'} | {f.frame or '–'} | {f.doc} |")
    lines += ["", "Required metadata keys: " + ", ".join(f"`{k}`" for k in spec.metadata_required), ""]
    return "\n".join(lines)
