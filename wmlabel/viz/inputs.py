"""Finding and loading what the viewer shows: one clip of any stage's output plus its side files.

A clip is one Parquet file (``human_motion``, ``robot_motion`` or ``labels``). Side inputs are looked up
defensively, since every stage writes a different subset: the retarget report
``_reports/<clip_id>.retarget.json`` (per-frame keypoint errors), a prediction file (column ``wm_pred``)
and a human motion to compare with.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.errors import InputError, SchemaError


@dataclass
class ClipInputs:
    """Everything loaded for one clip. ``motion`` is None for a ``human_motion`` file."""

    path: Path
    kind: str  # schema of the main file
    clip_id: str
    fps: float
    num_frames: int
    motion: object | None = None  # RobotMotion
    labels: object | None = None  # Labels
    human: object | None = None  # HumanMotion: the main file (human_motion input) or the --compare file
    scene: object | None = None  # Scene (robot frame for robot input; human frame allowed for human input)
    prediction: np.ndarray | None = None  # (T, K) predicted relaxation levels (wm_pred)
    keypoint_errors_m: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T,) per-frame errors
    notes: list[str] = field(default_factory=list)  # what was looked for and not used, for the user


def _clip_of(path: Path) -> str | None:
    try:
        return wds.read_metadata(path).get("clip_id")
    except SchemaError:
        return None


def _schema_of(path: Path) -> str | None:
    try:
        return wds.read_metadata(path).get("schema")
    except SchemaError:
        return None


def find_clip_file(path: str | Path, clip: str | None = None) -> Path:
    """The Parquet file of ``clip`` in a file or dataset directory.

    A directory holding one clip needs no ``clip``; with several, ``clip`` must name one.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("no such file or directory", path)
    if path.is_file():
        if clip is not None and _clip_of(path) != clip:
            raise InputError(f"holds clip '{_clip_of(path)}', not '{clip}'", path)
        return path
    files = list(wds.iter_parquet_files([path]))
    if not files:
        raise InputError("no Parquet files in the directory", path)
    if clip is None:
        if len(files) == 1:
            return files[0]
        ids = [_clip_of(f) or f.stem for f in files]
        shown = ", ".join(ids[:12]) + (", ..." if len(ids) > 12 else "")
        raise InputError(f"holds {len(files)} clips; choose one with --clip ({shown})", path)
    for f in files:
        if _clip_of(f) == clip:
            return f
    # clip ids are file stems after clip_path's sanitising; accept the stem too
    for f in files:
        if f.stem == clip or f == wds.clip_path(path, clip):
            return f
    raise InputError(f"no clip '{clip}' in the directory", path)


def load_clip(
    path: str | Path,
    clip: str | None = None,
    compare: str | Path | bool | None = None,
    prediction: str | Path | None = None,
) -> ClipInputs:
    """Load a clip and its side inputs.

    ``compare``: a human_motion file or directory to show beside a robot clip; ``True`` looks for the
    clip's human_motion among sibling dataset directories. ``prediction``: a file with a ``wm_pred``
    column (one row per frame of this clip, or rows of several clips told apart by ``clip_id``).
    """
    from wmlabel.motion import HumanMotion, Labels, RobotMotion
    from wmlabel.scene import Scene

    file = find_clip_file(path, clip)
    table, md = wds.read_table(file)
    kind = md["schema"]
    inputs = ClipInputs(path=file, kind=kind, clip_id=md["clip_id"], fps=float(md["fps"]), num_frames=table.num_rows)
    if kind == "human_motion":
        inputs.human = HumanMotion.from_table(table, md)
    elif kind == "labels":
        inputs.labels = Labels.from_table(table, md)
        inputs.motion = inputs.labels.motion
    else:
        inputs.motion = RobotMotion.from_table(table, md)
    # labels carry the scene; scripted motions (wmlabel.testing.scripted) carry the one they were made for
    scene_dict = md.get("scene") or (md.get("scripted") or {}).get("scene")
    if scene_dict:
        inputs.scene = Scene.from_dict(scene_dict)
        if inputs.motion is not None and inputs.scene.frame != "robot":
            inputs.notes.append(
                f"scene '{inputs.scene.name}' is in the human frame; it is not drawn with the robot (annotate maps it)"
            )
    if inputs.motion is not None:
        inputs.keypoint_errors_m = load_keypoint_errors(file, inputs.clip_id, inputs.num_frames, inputs.notes)
        if prediction is not None:
            inputs.prediction = load_prediction(prediction, inputs.clip_id, inputs.num_frames, len(md["joint_names"]))
        if compare:
            human_file = (
                find_human_file(file, inputs.clip_id)
                if compare is True
                else find_clip_file(compare, inputs.clip_id if Path(compare).is_dir() else None)
            )
            if human_file is None:
                inputs.notes.append(f"no human_motion file found for clip '{inputs.clip_id}' to compare with")
            else:
                htable, hmd = wds.read_table(human_file, "human_motion")
                inputs.human = HumanMotion.from_table(htable, hmd)
    elif prediction is not None:
        raise InputError("a prediction can only be shown with a robot clip (robot_motion or labels)", prediction)
    elif compare:
        raise InputError("--compare needs a robot clip (robot_motion or labels); this is a human_motion file", file)
    return inputs


def find_human_file(robot_file: Path, clip_id: str) -> Path | None:
    """A human_motion file of ``clip_id`` in the robot file's directory or its sibling directories."""
    for d in [robot_file.parent] + _sibling_dirs(robot_file.parent):
        for f in sorted(d.glob("*.parquet")):
            try:
                md = wds.read_metadata(f)
            except SchemaError:
                continue
            if md.get("schema") == "human_motion" and md.get("clip_id") == clip_id:
                return f
    return None


def _sibling_dirs(directory: Path, limit: int = 64) -> list[Path]:
    """Other dataset directories beside ``directory`` (a pipeline's stage outputs), at most ``limit``:
    the look-up must stay cheap when the file sits somewhere like a home directory."""
    try:
        entries = sorted(directory.resolve().parent.iterdir())
    except OSError:
        return []
    out = [d for d in entries if d.is_dir() and d != directory.resolve() and not d.name.startswith((".", "_"))]
    return out[:limit]


# ---------------------------------------------------------------------------- prediction


def load_prediction(path: str | Path, clip_id: str, num_frames: int, num_joints: int) -> np.ndarray:
    """(T, K) predicted relaxation levels of ``clip_id`` from a file with a ``wm_pred`` column.

    Validated through the schema registry when the file names a known schema (``wm_prediction``);
    otherwise read as plain Parquet, which is enough to show it.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    if path.is_dir():
        # a prediction directory may also hold the labels themselves: prefer wm_prediction files
        preds = [
            f
            for f in wds.iter_parquet_files([path])
            if _schema_of(f) == "wm_prediction" and (_clip_of(f) == clip_id or f.name.startswith(f"{clip_id}."))
        ]
        path = preds[0] if preds else find_clip_file(path, clip_id)
    try:
        table, _ = wds.read_table(path)
    except SchemaError as exc:
        if not path.is_file():
            raise
        try:
            table = pq.read_table(path)
        except Exception:
            raise exc from None
    if "wm_pred" not in table.column_names:
        raise InputError("has no 'wm_pred' column (not a prediction file)", path)
    if "clip_id" in table.column_names:
        ids = np.asarray(table.column("clip_id").to_pylist())
        if (ids == clip_id).any():
            table = table.filter(ids == clip_id)
        elif len(set(ids)) > 1 or (len(ids) and ids[0] != clip_id):
            raise InputError(f"has no rows of clip '{clip_id}'", path)
    if "frame" in table.column_names:
        order = np.argsort(np.asarray(table.column("frame").to_numpy(zero_copy_only=False)), kind="stable")
        table = table.take(order)
    from wmlabel.motion import fixed_list_to_numpy

    col = table.column("wm_pred")
    try:
        pred = fixed_list_to_numpy(col, (num_joints,))
    except Exception:
        raise InputError(f"column 'wm_pred' is not {num_joints} values per row", path) from None
    if len(pred) != num_frames:
        raise InputError(
            f"has {len(pred)} prediction rows for clip '{clip_id}', the clip has {num_frames} frames", path
        )
    return pred


# ---------------------------------------------------------------------------- retarget report


def find_report(file: Path, clip_id: str) -> Path | None:
    """``_reports/<clip_id>.retarget.json`` next to the file, or in a sibling dataset directory (the
    retarget stage's output, when the file comes from a later stage)."""
    names = {f"{clip_id}.retarget.json", f"{wds.clip_path('.', clip_id).stem}.retarget.json"}
    for d in [file.parent] + _sibling_dirs(file.parent):
        for n in names:
            p = d / "_reports" / n
            if p.is_file():
                return p
    return None


_ERROR_KEY = re.compile(r"err", re.IGNORECASE)


def keypoint_errors_from_report(report: dict, num_frames: int) -> dict[str, np.ndarray]:
    """Per-frame keypoint errors (metres) found in a retarget report, keyed by series name.

    The report layout is the retarget stage's; this reads any entry whose key mentions "err" and
    that holds one value per frame ((T,) -> one series; (T, n) -> one series per keypoint, named by a
    sibling list of keypoint names when there is one), searching nested dicts.
    """
    out: dict[str, np.ndarray] = {}

    def names_near(scopes: list[dict], n: int) -> list[str] | None:
        for d in reversed(scopes):  # the innermost dict first, then its parents
            for k, v in d.items():
                if (
                    isinstance(v, list)
                    and len(v) == n
                    and all(isinstance(s, str) for s in v)
                    and re.search(r"name|keypoint|link|bod", k, re.IGNORECASE)
                ):
                    return v
        return None

    def visit(d: dict, prefix: str, scopes: list[dict]) -> None:
        scopes = scopes + [d]
        for k, v in d.items():
            if isinstance(v, dict):
                # {keypoint: [T values]} dicts
                if _ERROR_KEY.search(k) and v and all(isinstance(x, list) and len(x) == num_frames for x in v.values()):
                    for name, series in v.items():
                        arr = _as_float(series)
                        if arr is not None and arr.ndim == 1:
                            out[f"{prefix}{k}/{name}"] = arr
                    continue
                visit(v, f"{prefix}{k}/", scopes)
                continue
            if not (_ERROR_KEY.search(k) and isinstance(v, list) and len(v) == num_frames):
                continue
            arr = _as_float(v)
            if arr is None:
                continue
            if arr.ndim == 1:
                out[f"{prefix}{k}"] = arr
            elif arr.ndim == 2:
                names = names_near(scopes, arr.shape[1]) or [str(i) for i in range(arr.shape[1])]
                for i, name in enumerate(names):
                    out[f"{prefix}{k}/{name}"] = arr[:, i]

    visit(report, "", [])
    return out


def _as_float(v) -> np.ndarray | None:
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return arr if arr.ndim in (1, 2) else None


def load_keypoint_errors(file: Path, clip_id: str, num_frames: int, notes: list[str]) -> dict[str, np.ndarray]:
    report = find_report(file, clip_id)
    if report is None:
        return {}
    try:
        data = json.loads(report.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        notes.append(f"{report}: not readable JSON ({exc}); keypoint errors not shown")
        return {}
    errors = keypoint_errors_from_report(data, num_frames) if isinstance(data, dict) else {}
    if not errors:
        notes.append(f"{report}: no per-frame error series of {num_frames} frames; keypoint errors not shown")
    return errors
