from __future__ import annotations

from pathlib import Path

import typer


def main(
    inputs: list[Path] = typer.Argument(
        ...,
        help="Motion files (AMASS .npz, GVHMR .pt, BVH, human_motion .parquet) or directories (searched recursively).",
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Output dataset directory (robot_motion Parquet, one file per clip; reports under _reports/).",
    ),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile."),
    fps: float | None = typer.Option(None, "--fps", help="Output frame rate (default: the source's)."),
    config: Path | None = typer.Option(
        None, "--config", help="TOML merged over the robot's retarget config (body map, weights, scales, solver)."
    ),
    body_model_dir: Path | None = typer.Option(
        None, "--body-model-dir", help="Folder with SMPL/SMPL-H/SMPL-X model files (else the neutral skeleton)."
    ),
    height_m: float | None = typer.Option(
        None, "--height-m", help="Subject stature in metres (overrides the estimate)."
    ),
    method: str | None = typer.Option(None, "--method", help="IK solver: dls (fast, default) or mink (reference)."),
) -> None:
    """Retarget human motion onto the robot: keypoint IK, ground alignment, quality report per clip."""
    from wmlabel.cliutil import print_table, run_each
    from wmlabel.errors import InputError
    from wmlabel.ingest import iter_source_files
    from wmlabel.retarget import default_config
    from wmlabel.robots import get_profile
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids, source_clip_ids
    from wmlabel.stages.output import ensure_writable
    from wmlabel.stages.retarget import RetargetStage, retarget_file

    profile = get_profile(robot)
    cfg = default_config(profile, config)
    if method is not None:
        cfg.method = method
    stage = RetargetStage(profile, cfg, fps=fps, body_model_dir=body_model_dir, height_m=height_m, config_path=config)
    files = iter_source_files(inputs)
    if not files:
        raise InputError("no motion files found in the inputs")
    check_out_not_in_inputs(out, inputs)
    check_unique_clip_ids(source_clip_ids(files))
    ensure_writable(out)
    claimed: dict[str, str] = {}
    batch = run_each(files, lambda f: retarget_file(f, out, stage, claimed=claimed), description="retarget")
    rows = [
        (
            c.clip_id,
            c.num_frames,
            f"{c.fps:g}",
            r["keypoint_error_mean_m"],
            r["keypoint_error_max_m"],
            r["foot_skate_mean_m_s"],
            r["ground_penetration_max_m"],
            r["joint_limit_violations"],
            r["velocity_limit_violations"],
            r["mean_jerk_rad_s3"],
        )
        for clips in batch.results
        for c in clips
        for r in (c.report,)
    ]
    if rows:
        print_table(
            f"retarget -> {out} ({profile.name})",
            [
                "clip",
                "frames",
                "fps",
                "kp err mean m",
                "kp err max m",
                "skate m/s",
                "penetration m",
                "limit viol",
                "vel viol",
                "jerk rad/s3",
            ],
            rows,
        )
    typer.echo(f"{len(rows)} clip(s) written to {out}, {len(batch.failures)} file(s) failed")
    if batch.failures:
        raise typer.Exit(1)
