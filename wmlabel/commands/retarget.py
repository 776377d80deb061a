from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def main(
    inputs: List[Path] = typer.Argument(..., help="Motion files (AMASS .npz, GVHMR .pt, BVH, human_motion .parquet) or directories (searched recursively)."),
    out: Path = typer.Option(..., "--out", help="Output dataset directory (robot_motion Parquet, one file per clip; reports under _reports/)."),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Output frame rate (default: the source's)."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML merged over the robot's retarget config (body map, weights, scales, solver)."),
    body_model_dir: Optional[Path] = typer.Option(None, "--body-model-dir", help="Folder with SMPL/SMPL-H/SMPL-X model files (else the neutral skeleton)."),
    height_m: Optional[float] = typer.Option(None, "--height-m", help="Subject stature in metres (overrides the estimate)."),
    method: Optional[str] = typer.Option(None, "--method", help="IK solver: dls (fast, default) or mink (reference)."),
) -> None:
    """Retarget human motion onto the robot: keypoint IK, ground alignment, quality report per clip."""
    import json

    from wmlabel import dataset as wds
    from wmlabel.cliutil import print_table, progress
    from wmlabel.errors import InputError, WeightlessError
    from wmlabel.ingest import iter_source_files, read_source
    from wmlabel.motion import save_robot_motion
    from wmlabel.retarget import default_config, retarget
    from wmlabel.robots import get_profile

    profile = get_profile(robot)
    cfg = default_config(profile, config)
    if method is not None:
        if method not in ("dls", "mink"):
            raise InputError(f"--method must be dls or mink, not '{method}'")
        cfg.method = method
    if fps is not None and not fps > 0:
        raise InputError(f"--fps must be positive, got {fps}")
    files = iter_source_files(inputs)
    if not files:
        raise InputError("no motion files found in the inputs")
    reports_dir = out / "_reports"
    rows, failed = [], 0
    params = {"robot": robot, "fps": fps, "config": None if config is None else str(config), "body_model_dir": None if body_model_dir is None else str(body_model_dir), "height_m": height_m, "method": cfg.method}
    for f in progress(files, total=len(files), description="retarget"):
        try:
            for human in read_source(f, body_model_dir=body_model_dir, height_m=height_m):
                motion, report = retarget(human, profile, cfg, fps=fps)
                md = wds.derive_metadata(human.full_metadata(), "robot_motion", "retarget", params,
                                         robot=profile.name, joint_names=list(profile.joint_names), fps=float(motion.fps),
                                         retarget=motion.metadata["retarget"])
                motion.metadata = md
                path = save_robot_motion(motion, wds.clip_path(out, motion.clip_id))
                report["output"] = str(path)
                reports_dir.mkdir(parents=True, exist_ok=True)
                wds.atomic_write_text(reports_dir / f"{motion.clip_id}.retarget.json", json.dumps(report, indent=1))
                rows.append((motion.clip_id, motion.num_frames, f"{motion.fps:g}", report["keypoint_error_mean_m"], report["keypoint_error_max_m"],
                             report["foot_skate_mean_m_s"], report["ground_penetration_max_m"], report["joint_limit_violations"],
                             report["velocity_limit_violations"], report["mean_jerk_rad_s3"]))
        except (WeightlessError, ValueError) as exc:
            failed += 1
            msg = str(exc) if isinstance(exc, WeightlessError) else f"{f}: {exc}"
            typer.echo(f"error: {msg} (skipped)", err=True)
    if rows:
        print_table(f"retarget -> {out} ({profile.name})", ["clip", "frames", "fps", "kp err mean m", "kp err max m", "skate m/s", "penetration m", "limit viol", "vel viol", "jerk rad/s3"], rows)
    typer.echo(f"{len(rows)} clip(s) written to {out}, {failed} file(s) failed")
    if failed:
        raise typer.Exit(1)
