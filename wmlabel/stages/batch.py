"""A batch of input files through one stage: the checks before any work, and the per-file loop.

Before any file is processed a batch is refused (:class:`InputError`, nothing written) when

* ``--out`` is an input folder, lies inside one, or is the folder of an input file
  (:func:`check_out_not_in_inputs`): outputs would overwrite inputs or be read back as inputs;
* two inputs would write the same clip (:func:`check_unique_clip_ids`): ``a/walk.npz`` and
  ``b/walk.npz``, or names that clean up to the same clip id.

While it runs, one file that fails — with an :class:`InputError` from a reader or with any other
exception — is reported in one line (:func:`file_error_line`) and the rest is processed (the
commands' loop is ``wmlabel.cliutil.run_each``); an :class:`~wmlabel.stages.output.OutputError`
(read-only or full output folder) stops the batch, since every later file would fail the same way.
"""

from __future__ import annotations

import traceback
from collections.abc import Iterable, Sequence
from pathlib import Path

from wmlabel.errors import InputError, WeightlessError


def _resolved(p: str | Path) -> Path:
    return Path(p).expanduser().resolve()


def _is_within(child: Path, parent: Path) -> bool:
    return child == parent or parent in child.parents


#: the highest frame rate an option may ask for (Hz): motion capture records at up to a few hundred
MAX_RATE_HZ = 1000.0


def check_rate(value, option: str) -> float:
    """A frame-rate option (``--fps``) as a float, refused up front unless finite and in (0, MAX_RATE_HZ]."""
    import math

    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and 0 < value <= MAX_RATE_HZ):
        raise InputError(f"{option} must be a frame rate above 0 and at most {MAX_RATE_HZ:g} Hz, got {value!r}")
    return float(value)


def check_out_not_in_inputs(out: str | Path, inputs: Iterable[str | Path]) -> None:
    """Refuse an output folder that is an input folder (or inside one) or the folder of an input file."""
    out_r = _resolved(out)
    for p in inputs:
        p_r = _resolved(p)
        if p_r.is_dir() and _is_within(out_r, p_r):
            where = "is" if out_r == p_r else "is inside"
            raise InputError(
                f"--out {where} the input folder {p}: outputs would overwrite the input or be read "
                "back as input; choose another --out",
                out,
            )
        if p_r.is_file() and out_r == p_r.parent:
            raise InputError(
                f"--out is the folder of the input {p}: outputs would overwrite the input or mix with "
                "the inputs; choose another --out",
                out,
            )


def check_unique_clip_ids(pairs: Iterable[tuple[str | Path, str]]) -> None:
    """Refuse two inputs that would write the same clip file. ``pairs``: (input file, clip id)."""
    from wmlabel.dataset import clip_path

    seen: dict[str, tuple[str | Path, str]] = {}
    for f, clip_id in pairs:
        name = clip_path(".", clip_id).name
        if name in seen:
            other, other_id = seen[name]
            same = f"'{clip_id}'" if clip_id == other_id else f"'{other_id}' / '{clip_id}' (file {name})"
            raise InputError(
                f"two inputs would write the same clip {same} ({other} and {f}); rename one or split the run"
            )
        seen[name] = (f, clip_id)


def claim_clip(claimed: dict[str, str] | None, target: Path, clip_id: str, source: str | Path) -> None:
    """Record that ``source`` writes ``target``; refuse when another input of the batch already did.

    ``claimed`` (clip file name → input) is shared by the files of one batch; None checks nothing."""
    if claimed is None:
        return
    other = claimed.get(target.name)
    if other is not None and other != str(source):
        raise InputError(f"clip '{clip_id}' was already written from {other}; not overwritten", source)
    claimed[target.name] = str(source)


def source_clip_ids(files: Sequence[Path]) -> list[tuple[Path, str]]:
    """(file, clip id) of motion source files: from their names (what the readers name the clip), from
    the metadata for the project's own Parquet files."""
    from wmlabel.ingest.common import clip_id_for

    parquet = [f for f in files if Path(f).suffix.lower() == ".parquet"]
    return [(f, clip_id_for(Path(f))) for f in files if f not in parquet] + parquet_clip_ids(parquet)


def parquet_clip_ids(files: Sequence[Path]) -> list[tuple[Path, str]]:
    """(file, clip id) of Parquet inputs, from their metadata (an unreadable file is left to the loop)."""
    from wmlabel.dataset import read_metadata

    out = []
    for f in files:
        try:
            out.append((f, str(read_metadata(f)["clip_id"])))
        except (WeightlessError, KeyError):
            continue
    return out


def error_text(exc: BaseException) -> str:
    """One line for a failure: the message of a :class:`WeightlessError` (it names the file), else the
    exception type, message and innermost frame (an unexpected failure, kept debuggable)."""
    if isinstance(exc, WeightlessError):
        msg = str(exc)
    else:
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        msg = f"{type(exc).__name__}: {exc}{where}"
    return msg.splitlines()[0] if msg.strip() else type(exc).__name__


def file_error_line(exc: BaseException, path: str | Path) -> str:
    """``FILE: problem`` — the file is prefixed unless the message already starts with it. When the bad file is
    another one than the input (a body model the input needs, say), that file leads and the input follows."""
    msg = error_text(exc)
    if isinstance(exc, InputError) and exc.path is not None and exc.path != Path(path):
        return f"{msg} (input {path})"
    return msg if msg.startswith(str(path)) else f"{path}: {msg}"
