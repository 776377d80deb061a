from __future__ import annotations

from pathlib import Path

import typer


def main(
    paths: list[Path] = typer.Argument(..., help="robot_motion Parquet files or dataset directories."),
    out: Path = typer.Option(
        ..., "--out", help="Output dataset directory (one robot_motion file per clip; reports in _reports/)."
    ),
    factor: int | None = typer.Option(
        None, "--factor", help="Downsample by this integer factor (>= 1). Default: from --target-fps."
    ),
    target_fps: float | None = typer.Option(
        None, "--target-fps", help="Downsample to about this rate (Hz): factor = round(fps / F). Default 25 Hz."
    ),
    window: int = typer.Option(
        3, "--window", help="Causal moving-average window, in samples of the downsampled signal."
    ),
    median: int = typer.Option(3, "--median", help="Median window (odd), in samples of the downsampled signal."),
    no_lag_compensation: bool = typer.Option(
        False, "--no-lag-compensation", help="Leave the moving average's delay in (the paper, literally)."
    ),
    downsample: str = typer.Option(
        "mean", "--downsample", help="'mean' (block average, anti-aliasing) or 'pick' (every f-th frame)."
    ),
    paper_order: bool = typer.Option(
        False,
        "--paper-order",
        help="Moving average before the median, as the paper writes it (spikes survive as plateaus).",
    ),
) -> None:
    """Smooth robot motion: downsample, median filter, causal moving average, interpolate back.

    Joint angles and the root position are filtered per channel, the root orientation in rotation-vector
    space with slerp; joint angles are clipped to the robot's limits and velocities recomputed. The moving
    average's delay is compensated unless --no-lag-compensation.

    Writes one robot_motion file per clip to --out, the report to --out/_reports/<clip>.smooth.json, and
    prints a table. A labels file is refused: smoothing comes before annotation.
    """
    from wmlabel import dataset as wds
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.smooth import SmoothConfig
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids
    from wmlabel.stages.output import ensure_writable
    from wmlabel.stages.smooth import check_smooth_input, smooth_file

    if factor is not None and target_fps is not None:
        raise InputError("give either --factor or --target-fps, not both")
    # Parameter errors stop here (SmoothConfig validates itself), before any file is read or written.
    cfg = SmoothConfig(
        downsample_factor=factor,
        target_fps=target_fps if target_fps is not None else (None if factor is not None else SmoothConfig.target_fps),
        downsample_method=downsample,
        ma_window_samples=window,
        median_window_samples=median,
        median_first=not paper_order,
        lag_compensation=not no_lag_compensation,
    )
    files = list(wds.iter_parquet_files(paths))
    if not files:
        raise InputError("no Parquet files found", paths[0] if len(paths) == 1 else None)
    check_out_not_in_inputs(out, paths)
    out_dir = out.resolve()

    # Pre-pass (metadata and row counts only): refuse what cannot work before writing anything.
    checked = run_each(files, lambda f: (f, check_smooth_input(f, cfg)), description="check")
    check_unique_clip_ids(checked.results)
    todo = [f for f, _ in checked.results]
    if todo:
        ensure_writable(out_dir)
    batch = run_each(todo, lambda f: smooth_file(f, out_dir, cfg), description="smooth")
    rows = _print_reports([c.report for c in batch.results], out_dir)
    failures = checked.failures + batch.failures
    if failures:
        typer.echo(f"{len(failures)} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)


#: the printed table: (column header, key of the smooth report)
_COLUMNS = (
    ("clip", "clip_id"),
    ("frames", "frames"),
    ("fps", "fps"),
    ("factor", "downsample_factor"),
    ("lag frames", "lag_frames"),
    ("lag s", "lag_s"),
    ("compensated", "lag_compensated"),
    ("jitter before rad/f²", "jitter_before_rad_per_frame2"),
    ("jitter after rad/f²", "jitter_after_rad_per_frame2"),
    ("max dev rad", "max_dev_joint_rad"),
    ("max dev root m", "max_dev_root_pos_m"),
    ("max dev root rad", "max_dev_root_rot_rad"),
)


def _print_reports(reports: list[dict], out_dir: Path) -> list[tuple]:
    """One table row per smoothed clip (printed when there is one); returns the rows."""
    from wmlabel.tables import print_table

    def cell(r: dict, key: str):
        return ("yes" if r[key] else "no") if key == "lag_compensated" else r[key]

    rows = [tuple(cell(r, key) for _, key in _COLUMNS) for r in reports]
    if rows:
        print_table(f"smooth → {out_dir}", [name for name, _ in _COLUMNS], rows)
    return rows
