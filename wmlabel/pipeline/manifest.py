"""The run's records under the output root: the manifest, the errors file, the summary file.

``_manifest.jsonl`` records, per input, the keys of the outputs written (see ``pipeline.keys``). The
parent process alone writes it, one appended line per finished input (the last line for an input
wins; a line cut short by a kill is ignored), compacted at the end of a run. ``_errors.jsonl`` holds
this run's failures, one line each: file, clip id, stage, error, time.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path

from wmlabel.pipeline.config import STAGE_DIRS, STAGES
from wmlabel.pipeline.tasks import InputResult
from wmlabel.stages.output import json_default

MANIFEST_NAME = "_manifest.jsonl"
ERRORS_NAME = "_errors.jsonl"
SUMMARY_NAME = "_summary.json"


def now_utc() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def manifest_key(input_path: str | Path, root: str | Path) -> str:
    """The manifest's name for an input: relative to the output root when it lies inside it (the demo's
    generated inputs: an output folder moved or copied elsewhere stays up to date), else absolute."""
    p, r = Path(input_path).resolve(), Path(root).resolve()
    try:
        return "./" + p.relative_to(r).as_posix()
    except ValueError:
        return str(p)


def load_manifest(root: Path) -> dict[str, dict]:
    """input path → its latest manifest entry (lines cut short by a kill are ignored)."""
    path = Path(root) / MANIFEST_NAME
    entries: dict[str, dict] = {}
    if not path.is_file():
        return entries
    for line in path.read_text().splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(e, dict) and "input" in e:
            if e.get("removed"):
                entries.pop(e["input"], None)
            else:
                entries[e["input"]] = e
    return entries


def append_line(path: Path, record: dict) -> None:
    """Append one JSON line and flush it to disk (a kill loses at most the line being written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fh.write(json.dumps(record, sort_keys=True, default=json_default) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def manifest_entry(res: InputResult) -> dict:
    """The manifest line of a finished input: only its fully labelled clips are remembered."""
    clips = {}
    for c in res.clips:
        if c.status.get("annotate") not in ("done", "skipped"):
            continue
        clips[c.clip_id] = {
            **{s: {"key": c.keys[s], "output": c.outputs[s]} for s in STAGES},
            "frames": c.frames,
            "weightless_fraction": c.weightless_fraction,
            "interval_s": c.interval_s,
            "interval_count": c.interval_count,
        }
    return {
        "input": res.manifest_key or res.input_path,
        "file": res.input_path,
        "sha256": res.input_sha256,
        "retarget_key": res.retarget_key,
        "clips": clips,
        "time_utc": now_utc(),
    }


def compact_manifest(path: Path) -> None:
    """Rewrite the manifest with one line per input (its latest entry)."""
    from wmlabel.dataset import atomic_write_text

    if path.is_file():
        entries = load_manifest(path.parent)
        atomic_write_text(path, "".join(json.dumps(e, sort_keys=True) + "\n" for e in entries.values()))


def clean_temp_files(root: Path) -> None:
    """Remove temp files a killed worker left behind (atomic writes use hidden ``.<name>.*.tmp``)."""
    for stage in STAGES:
        d = root / STAGE_DIRS[stage]
        if d.is_dir():
            for tmp in list(d.glob(".*.tmp")) + list(d.glob("_reports/.*.tmp")):
                tmp.unlink(missing_ok=True)
