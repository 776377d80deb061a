from __future__ import annotations

from pathlib import Path

import typer


def main(
    path: Path = typer.Argument(
        ..., help="A peer motion file, or a directory searched recursively for files of the format's extension."
    ),
    fmt: str = typer.Option(..., "--format", help="gmr-pkl | mjlab-npz | holosoma-npz | csv (see docs/formats.md)."),
    robot: str = typer.Option(
        "g1_23dof", "--robot", help="Profile to import into (name or .toml); joints are mapped by name."
    ),
    out: Path = typer.Option(..., "--out", help="Output dataset directory (one robot_motion file per clip)."),
    joint_names: str | None = typer.Option(
        None,
        "--joint-names",
        help="Comma-separated names of the file's joint columns, or @FILE with one per line (for files without names).",
    ),
    fps: float | None = typer.Option(
        None, "--fps", help="Frame rate for files that do not store one (headerless CSV)."
    ),
) -> None:
    """Import GMR .pkl, mjlab- or holosoma-style .npz or CSV motions into robot_motion files.

    An .npz whose joint_pos is MuJoCo's qpos (root xyz + quaternion wxyz + joints, as holosoma writes) is told from
    a joints-only one by its widths and joint_names, with either npz format.

    Joints are matched by name (a '_joint' suffix is ignored): profile joints the file lacks are locked at 0 rad,
    file joints the profile lacks are dropped, each with a warning. A 29- or 23-joint G1 file without names is read
    in MuJoCo order, with a warning. Bad input (NaNs, zero-norm quaternions, wrong joint count, unknown joint names)
    is reported naming the file and field, and nothing is written for it.
    """

    from wmlabel.errors import InputError
    from wmlabel.interop import EXTENSIONS, FORMATS
    from wmlabel.progress import track
    from wmlabel.robots import get_profile
    from wmlabel.stages.batch import check_out_not_in_inputs, check_rate, file_error_line
    from wmlabel.stages.output import OutputError, check_out_path
    from wmlabel.tables import print_table

    if fmt not in FORMATS:
        raise InputError(f"unknown --format '{fmt}' (known: {', '.join(FORMATS)})")
    profile = get_profile(robot)
    names = _parse_names(joint_names)
    if fps is not None:
        check_rate(fps, "--fps")
    files = _input_files(path, EXTENSIONS[fmt])
    check_out_path(out)
    check_out_not_in_inputs(out, [path])

    failures, rows, seen = [], [], {}
    for f in track(files, description=f"import {fmt}"):
        try:
            rows.append(_import_one(f, fmt, profile, names, fps, out, seen))
        except OutputError:
            raise
        except Exception as exc:  # one bad file is reported naming it, and the rest is imported
            failures.append(file_error_line(exc, f))
            typer.echo(f"error: {failures[-1]}", err=True)
    if rows:
        print_table(
            f"import {fmt} → {profile.name}",
            ["clip", "frames", "fps", "file joints", "locked", "dropped", "file"],
            rows,
        )
    if failures:
        typer.echo(f"{len(failures)} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)


def _import_one(f: Path, fmt: str, profile, names, fps, out: Path, seen: dict) -> tuple:
    """Import one file into ``out/<clip>.parquet``; its row for the summary table."""
    import warnings

    from wmlabel import dataset as wds
    from wmlabel.cliutil import reissue_warnings
    from wmlabel.errors import InputError
    from wmlabel.interop import import_motion
    from wmlabel.motion import save_robot_motion
    from wmlabel.stages.output import writing

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        motion = import_motion(f, fmt, profile, joint_names=names, fps=fps)
    target = wds.clip_path(out, motion.clip_id)
    if target in seen:
        raise InputError(f"clip_id '{motion.clip_id}' also comes from {seen[target]}; outputs would collide", f)
    reissue_warnings(caught)
    with writing(out):
        save_robot_motion(motion, target)
    seen[target] = f
    facts = motion.metadata["import"]
    counts = [len(facts[k]) for k in ("file_joint_names", "locked_joints", "dropped_joints")]
    return (motion.clip_id, motion.num_frames, motion.fps, *counts, str(target))


def _input_files(path: Path, ext: str) -> list[Path]:
    """``path`` itself, or the ``ext`` files under a directory (``.``/``_``-prefixed parts skipped)."""
    from wmlabel.errors import InputError

    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError("no such file or directory", path)
    hidden = (".", "_")
    files = sorted(
        f
        for f in path.rglob(f"*{ext}")
        if f.is_file() and not any(p.startswith(hidden) for p in f.relative_to(path).parts)
    )
    if not files:
        raise InputError(f"no {ext} files in the directory", path)
    return files


def _parse_names(text: str | None) -> list[str] | None:
    from wmlabel.errors import InputError

    if text is None:
        return None
    if text.startswith("@"):
        p = Path(text[1:])
        if not p.is_file():
            raise InputError("joint names file not found", p)
        names = [ln.strip() for ln in p.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    else:
        names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--joint-names is empty")
    return names
