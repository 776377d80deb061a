"""Where a stage writes: the output folder's checks, report files, and write failures as one line.

Every stage writes one Parquet file per clip into its output folder (``dataset.clip_path``) and its
per-clip reports to ``<out>/_reports/<clip>.<report>.json`` (``report`` is the stage's name:
``retarget``, ``smooth``, ``annotate``, ``scene_infer``). The ``_`` prefix keeps the reports out of
dataset readers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from wmlabel.errors import WeightlessError

REPORTS_DIR = "_reports"
#: errno values that mean "this output folder cannot take the file": the whole batch stops
OUTPUT_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


class OutputError(WeightlessError):
    """The output folder cannot be written (read-only, no permission, disk full).

    Message: ``OUT: cannot write (<reason>)``."""

    def __init__(self, out_dir: str | Path, reason: str):
        self.out_dir = Path(out_dir)
        self.reason = reason
        super().__init__(f"{self.out_dir}: cannot write ({reason})")


def is_output_oserror(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in OUTPUT_ERRNOS


@contextlib.contextmanager
def writing(out_dir: str | Path) -> Iterator[None]:
    """Turn an ``OSError`` of a full, read-only or forbidden output folder into :class:`OutputError`."""
    try:
        yield
    except OSError as exc:
        if is_output_oserror(exc):
            raise OutputError(out_dir, exc.strerror or os.strerror(exc.errno)) from None
        raise


FILE_IN_THE_WAY = "a file is in the way: not a folder"


def file_in_the_way(folder: str | Path) -> Path | None:
    """The path that keeps ``folder`` from being a folder: ``folder`` itself or the nearest existing path above it
    when that is a file (or anything else that is not a folder); None when nothing is in the way."""
    folder = Path(folder)
    for p in (folder, *folder.parents):
        if p.is_dir():
            return None
        if p.exists() or p.is_symlink():
            return p
    return None


def check_out_path(out: str | Path, *, file: bool = False) -> Path:
    """Refuse an output path before any work and without creating anything (:class:`OutputError`): for a folder
    (``file`` False) a file in its place or above it; for a file (``file`` True) a folder in its place, or a file
    where one of its folders should be. Every command with an ``--out`` (or ``--save``) checks it here."""
    out = Path(out)
    if file and out.is_dir():
        raise OutputError(out, "a folder is in the way: not a file")
    blocker = file_in_the_way(out.parent if file else out)
    if blocker is not None:
        raise OutputError(blocker, FILE_IN_THE_WAY)
    return out


def ensure_writable(out_dir: str | Path) -> Path:
    """Create ``out_dir`` and check that a file can be created in it (before any clip is processed)."""
    out_dir = check_out_path(out_dir)
    with writing(out_dir):
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise OutputError(file_in_the_way(out_dir) or out_dir, FILE_IN_THE_WAY) from None
        fd, probe = tempfile.mkstemp(prefix=".write-check.", suffix=".tmp", dir=out_dir)
        os.close(fd)
        os.unlink(probe)
    return out_dir


def report_path(out_dir: str | Path, clip_id: str, report: str) -> Path:
    """``<out>/_reports/<clip>.<report>.json`` (the clip id made file-safe as for its Parquet file)."""
    from wmlabel.dataset import clip_path

    return Path(out_dir) / REPORTS_DIR / f"{clip_path(out_dir, clip_id).stem}.{report}.json"


def write_report(out_dir: str | Path, clip_id: str, report: str, content: dict) -> Path:
    """Write one report atomically (sorted keys, numpy values as plain numbers)."""
    from wmlabel.dataset import atomic_write_text

    path = report_path(out_dir, clip_id, report)
    with writing(out_dir):
        atomic_write_text(path, json.dumps(content, indent=2, sort_keys=True, default=json_default) + "\n")
    return path


def json_default(o):
    """JSON for numpy arrays and scalars and dataclasses; anything else as its ``str``."""
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return dataclasses.asdict(o)
    return str(o)
