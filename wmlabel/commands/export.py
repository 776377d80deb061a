from __future__ import annotations

from pathlib import Path

import typer


def main(
    path: Path = typer.Argument(..., help="A robot_motion or labels Parquet file, or a dataset directory."),
    fmt: str = typer.Option(..., "--format", help="mjlab-npz | holosoma-npz | gmr-pkl | csv (see docs/formats.md)."),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Output file (one clip, name ending in the format's extension) or directory (<clip_id>.<ext> per clip).",
    ),
    robot: str | None = typer.Option(
        None,
        "--robot",
        help=(
            "Write in this profile's joint layout (e.g. g1_29dof for 29-joint trackers; missing joints at 0). Default: "
            "the file's robot."
        ),
    ),
) -> None:
    """Export robot motion to mjlab-npz, holosoma-npz, gmr-pkl or csv for other trainers and tools.

    mjlab-npz holds joint state plus every body's world pose and velocity (bodies in MuJoCo's depth-first order,
    written into the file); holosoma-npz is the same with joint_pos / joint_vel as MuJoCo's qpos / qvel (root first,
    every joint of the MJCF, names with '_joint'), as holosoma's motion loader reads it; gmr-pkl is GMR's dict with
    root_rot in xyzw; csv has one row per frame and a header naming every column. A labels file exports its motion.
    """

    from wmlabel import dataset as wds
    from wmlabel.errors import InputError
    from wmlabel.interop import EXTENSIONS, FORMATS
    from wmlabel.progress import track
    from wmlabel.robots import get_profile
    from wmlabel.stages.batch import check_out_not_in_inputs, file_error_line
    from wmlabel.stages.output import OutputError, check_out_path
    from wmlabel.tables import print_table

    if fmt not in FORMATS:
        raise InputError(f"unknown --format '{fmt}' (known: {', '.join(FORMATS)})")
    ext = EXTENSIONS[fmt]
    target_profile = get_profile(robot) if robot else None
    files = list(wds.iter_parquet_files([path]))
    if not files:
        raise InputError("no Parquet files found", path)
    single = out.suffix.lower() == ext
    if single and len(files) > 1:
        raise InputError(f"{len(files)} clips to export but --out names one {ext} file; give a directory", out)
    if out.suffix and not single and out.suffix.lower() in {e for e in EXTENSIONS.values()}:
        raise InputError(f"--out ends in '{out.suffix}' but the format {fmt} writes '{ext}' files", out)
    check_out_path(out, file=single)
    if not single:
        check_out_not_in_inputs(out, [path])

    failures, rows, written = [], [], set()
    for f in track(files, description=f"export {fmt}"):
        try:
            rows.append(_export_one(f, fmt, out if single else None, out, target_profile, written))
        except OutputError:
            raise
        except Exception as exc:  # one bad clip is reported naming the input, and the rest is exported
            failures.append(file_error_line(exc, f))
            typer.echo(f"error: {failures[-1]}", err=True)
    if rows:
        print_table(f"export {fmt}", ["clip", "frames", "fps", "robot", "joints", "file"], rows)
    if failures:
        typer.echo(f"{len(failures)} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)


def _export_one(f: Path, fmt: str, single: Path | None, out: Path, target_profile, written: set) -> tuple:
    """Export one file (to ``single``, or ``out/<clip>.<ext>``); its row for the summary table."""
    import warnings

    from wmlabel import dataset as wds
    from wmlabel.cliutil import reissue_warnings
    from wmlabel.errors import InputError
    from wmlabel.interop import EXTENSIONS, export_motion
    from wmlabel.motion import check_robot, load_robot_motion
    from wmlabel.robots import get_profile
    from wmlabel.stages.output import writing

    md = wds.read_metadata(f)
    if md.get("schema") not in ("robot_motion", "labels"):
        raise InputError(f"is a '{md.get('schema')}' file; only robot_motion or labels files can be exported", f)
    motion = load_robot_motion(f)
    own = get_profile(motion.robot)
    check_robot(motion.full_metadata(), own, f)
    profile = target_profile or own
    target = single or out / (wds.clip_path(".", motion.clip_id).stem + EXTENSIONS[fmt])
    if target in written:
        raise InputError(f"clip_id '{motion.clip_id}' appears twice; {target} would be overwritten", f)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with writing(target.parent):
                export_motion(motion, profile, fmt, target)
        except InputError as exc:  # a problem of the clip is the input's, not the file it would have written
            if exc.path is None or exc.path == target:
                raise InputError(exc.problem.removesuffix("; nothing exported") + "; nothing exported", f) from None
            raise
    reissue_warnings(caught)
    written.add(target)
    return motion.clip_id, motion.num_frames, motion.fps, profile.name, profile.num_dof, str(target)
