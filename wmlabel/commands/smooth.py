from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def main(
    paths: List[Path] = typer.Argument(..., help="robot_motion Parquet files or dataset directories."),
    out: Path = typer.Option(..., "--out", help="Output dataset directory (one robot_motion file per clip; reports in _reports/)."),
    factor: Optional[int] = typer.Option(None, "--factor", help="Downsample by this integer factor (>= 1). Default: from --target-fps."),
    target_fps: Optional[float] = typer.Option(None, "--target-fps", help="Downsample to about this rate (Hz): factor = round(fps / F). Default 25 Hz."),
    window: int = typer.Option(3, "--window", help="Causal moving-average window, in samples of the downsampled signal."),
    median: int = typer.Option(3, "--median", help="Median window (odd), in samples of the downsampled signal."),
    no_lag_compensation: bool = typer.Option(False, "--no-lag-compensation", help="Leave the moving average's delay in (the paper, literally)."),
    downsample: str = typer.Option("mean", "--downsample", help="'mean' (block average, anti-aliasing) or 'pick' (every f-th frame)."),
    paper_order: bool = typer.Option(False, "--paper-order", help="Moving average before the median, as the paper writes it (spikes survive as plateaus)."),
) -> None:
    """Smooth robot motion: downsample, median filter, causal moving average, interpolate back.

    Joint angles and the root position are filtered per channel, the root orientation in rotation-vector space with slerp; joint angles are clipped to the robot's limits and velocities recomputed. The moving average's delay is compensated unless --no-lag-compensation.

    Writes one robot_motion file per clip to --out, the report to --out/_reports/<clip>.smooth.json, and prints a table. A labels file is refused: smoothing comes before annotation.
    """
    import json

    import pyarrow.parquet as pq

    from wmlabel import dataset as wds
    from wmlabel.cliutil import print_table, progress
    from wmlabel.errors import InputError, WeightlessError
    from wmlabel.motion import RobotMotion, check_robot, save_robot_motion
    from wmlabel.robots import get_profile
    from wmlabel.smooth import SmoothConfig, smooth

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
    out_dir = out.resolve()

    # Pre-pass (metadata and row counts only): refuse what cannot work before writing anything.
    failures: list[str] = []
    todo: list[tuple[Path, Path]] = []
    seen: dict[Path, Path] = {}
    for f in files:
        try:
            md = wds.read_metadata(f)
            kind = md.get("schema")
            if kind == "labels":
                raise InputError("is a labels file: smoothing comes before annotation; smooth its robot_motion and annotate again", f)
            if kind != "robot_motion":
                raise InputError(f"is a '{kind}' file, expected robot_motion", f)
            cfg.check_clip(pq.ParquetFile(f).metadata.num_rows, float(md["fps"]), f)
            target = wds.clip_path(out_dir, str(md["clip_id"]))
            if target.resolve() == f.resolve():
                raise InputError(f"output {target} would overwrite the input; choose another --out", f)
            if target in seen:
                raise InputError(f"clip_id '{md['clip_id']}' also comes from {seen[target]}; outputs would collide", f)
            seen[target] = f
            todo.append((f, target))
        except WeightlessError as exc:
            failures.append(str(exc))
            typer.echo(f"error: {exc}", err=True)

    rows = []
    for f, target in progress(todo, total=len(todo), description="smooth"):
        try:
            table, md = wds.read_table(f, "robot_motion")
            profile = get_profile(md["robot"])
            check_robot(md, profile, f)
            motion = RobotMotion.from_table(table, md)
            smoothed, report = smooth(motion, profile, cfg)
            report["input"] = {"file": str(f), "sha256": wds.file_sha256(f)}
            smoothed.metadata["smooth"] = report
            save_robot_motion(smoothed, target)
            wds.atomic_write_text(out_dir / "_reports" / f"{target.stem}.smooth.json", json.dumps(report, indent=2, sort_keys=True) + "\n")
        except WeightlessError as exc:
            failures.append(str(exc))
            typer.echo(f"error: {exc}", err=True)
            continue
        rows.append(
            (
                report["clip_id"],
                report["frames"],
                report["fps"],
                report["downsample_factor"],
                report["lag_frames"],
                report["lag_s"],
                "yes" if report["lag_compensated"] else "no",
                report["jitter_before_rad_per_frame2"],
                report["jitter_after_rad_per_frame2"],
                report["max_dev_joint_rad"],
                report["max_dev_root_pos_m"],
                report["max_dev_root_rot_rad"],
            )
        )
    if rows:
        print_table(
            f"smooth → {out_dir}",
            ["clip", "frames", "fps", "factor", "lag frames", "lag s", "compensated", "jitter before rad/f²", "jitter after rad/f²", "max dev rad", "max dev root m", "max dev root rad"],
            rows,
        )
    if failures:
        typer.echo(f"{len(failures)} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)
