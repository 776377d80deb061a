from __future__ import annotations

from pathlib import Path

import typer

from wmlabel.commands import source_options as opts


def main(
    inputs: list[Path] = typer.Argument(
        ..., help="Motion files (AMASS .npz, joint positions .npz / .npy, GVHMR .pt, BVH) or directories (recursive)."
    ),
    out: Path = typer.Option(..., "--out", help="Output dataset directory (human_motion Parquet, one file per clip)."),
    body_model_dir: Path | None = opts.BODY_MODEL_DIR,
    height_m: float | None = opts.HEIGHT_M,
    layout: str | None = opts.LAYOUT,
    fps: float | None = typer.Option(None, "--fps", help="Frame rate of joint-position files that store none."),
    up_axis: str | None = opts.UP_AXIS,
    units: str | None = opts.UNITS,
) -> None:
    """Read motion sources into human_motion Parquet (Z-up, metres, SMPL joint names, floor at z = 0)."""
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.ingest import iter_source_files
    from wmlabel.ingest.positions import PositionOptions
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids, source_clip_ids
    from wmlabel.stages.ingest import ingest_file
    from wmlabel.stages.output import ensure_writable
    from wmlabel.tables import print_table

    if height_m is not None and not height_m > 0:
        raise InputError(f"--height-m must be positive, got {height_m}")
    positions = PositionOptions(layout=layout, fps=fps, up_axis=up_axis, units=units)
    files = [f for f in iter_source_files(inputs) if f.suffix.lower() != ".parquet"]
    if not files:
        raise InputError("no motion files found in the inputs")
    check_out_not_in_inputs(out, inputs)
    check_unique_clip_ids(source_clip_ids(files))
    ensure_writable(out)
    claimed: dict[str, str] = {}
    batch = run_each(
        files,
        lambda f: ingest_file(
            f, out, body_model_dir=body_model_dir, height_m=height_m, claimed=claimed, positions=positions
        ),
        description="ingest",
    )
    rows = [
        (c.clip_id, c.num_frames, f"{c.fps:g}", c.num_joints, f"{c.subject_height_m:.2f}", c.format, c.path.name)
        for clips in batch.results
        for c in clips
    ]
    if rows:
        print_table(f"ingest -> {out}", ["clip", "frames", "fps", "joints", "height m", "format", "file"], rows)
    typer.echo(f"{len(rows)} clip(s) written to {out}, {len(batch.failures)} file(s) failed")
    if batch.failures:
        raise typer.Exit(1)
