from __future__ import annotations

from pathlib import Path

import typer

from wmlabel.commands import source_options as opts


def main(
    inputs: list[Path] = typer.Argument(
        ...,
        help="Motion files (AMASS .npz, joint positions .npz / .npy, GVHMR .pt, BVH, human_motion .parquet) or "
        "directories (searched recursively).",
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Output dataset directory (robot_motion Parquet, one file per clip; reports under _reports/).",
    ),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile."),
    fps: float | None = typer.Option(
        None, "--fps", help="Output frame rate (default: the source's); also the rate of position files with none."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="TOML merged over the robot's retarget config (body map, weights, scales, solver)."
    ),
    body_model_dir: Path | None = opts.BODY_MODEL_DIR,
    height_m: float | None = opts.HEIGHT_M,
    method: str | None = typer.Option(None, "--method", help="IK solver: dls (fast, default) or mink (reference)."),
    layout: str | None = opts.LAYOUT,
    up_axis: str | None = opts.UP_AXIS,
    units: str | None = opts.UNITS,
) -> None:
    """Retarget human motion onto the robot: keypoint IK, ground alignment, quality report per clip."""
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.ingest import iter_source_files
    from wmlabel.ingest.positions import PositionOptions
    from wmlabel.retarget import default_config
    from wmlabel.robots import get_profile
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids, source_clip_ids
    from wmlabel.stages.output import ensure_writable
    from wmlabel.stages.retarget import RetargetStage, retarget_file

    profile = get_profile(robot)
    cfg = default_config(profile, config)
    if method is not None:
        cfg.method = method
    positions = PositionOptions(layout=layout, up_axis=up_axis, units=units)
    stage = RetargetStage(
        profile,
        cfg,
        fps=fps,
        body_model_dir=body_model_dir,
        height_m=height_m,
        config_path=config,
        positions=positions,
    )
    files = iter_source_files(inputs)
    if not files:
        raise InputError("no motion files found in the inputs")
    check_out_not_in_inputs(out, inputs)
    check_unique_clip_ids(source_clip_ids(files))
    ensure_writable(out)
    claimed: dict[str, str] = {}
    batch = run_each(files, lambda f: retarget_file(f, out, stage, claimed=claimed), description="retarget")
    rows = _print_reports([c for clips in batch.results for c in clips], out, profile.name)
    typer.echo(f"{len(rows)} clip(s) written to {out}, {len(batch.failures)} file(s) failed")
    if batch.failures:
        raise typer.Exit(1)


#: the printed table: (column header, key of the retarget report)
_COLUMNS = (
    ("kp err mean m", "keypoint_error_mean_m"),
    ("kp err max m", "keypoint_error_max_m"),
    ("legs m", "keypoint_error_legs_mean_m"),
    ("arms m", "keypoint_error_arms_mean_m"),
    ("skate m/s", "foot_skate_mean_m_s"),
    ("penetration m", "ground_penetration_max_m"),
    ("limit viol", "joint_limit_violations"),
    ("vel viol", "velocity_limit_violations"),
    ("jerk rad/s3", "mean_jerk_rad_s3"),
)


def _print_reports(clips: list, out: Path, robot: str) -> list[tuple]:
    """One table row per retargeted clip (printed when there is one); returns the rows."""
    from wmlabel.tables import print_table

    rows = [(c.clip_id, c.num_frames, f"{c.fps:g}", *(c.report.get(key, "-") for _, key in _COLUMNS)) for c in clips]
    if rows:
        print_table(f"retarget -> {out} ({robot})", ["clip", "frames", "fps", *(n for n, _ in _COLUMNS)], rows)
    return rows
