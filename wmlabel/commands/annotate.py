from __future__ import annotations

from pathlib import Path

import typer


def main(
    paths: list[Path] = typer.Argument(..., help="robot_motion (or labels) Parquet files or dataset directories."),
    scene: str | None = typer.Option(
        None,
        "--scene",
        help="Preset spec (chair:seat_height_m=0.3, bed:incline_deg=45, wall:distance_m=0.35,side=left, flat) "
        "or a scene/mesh file, or 'infer' (fit seat/back/wall boxes to where each clip rests; "
        "docs/scene_inference.md). Default: the scene stored in each input's metadata.",
    ),
    out: Path = typer.Option(..., "--out", help="Output dataset directory for the labels files."),
    support_rule: str = typer.Option(
        "load",
        "--support-rule",
        help="load: a foot counts only when it bears load (quasi-static balance); contact: every contact counts.",
    ),
    contact_distance_m: float = typer.Option(
        0.02, "--contact-distance-m", help="Contact when a robot geom is within this distance of the scene (m)."
    ),
    min_contact_duration_s: float = typer.Option(
        0.1, "--min-contact-duration-s", help="Contact runs and gaps shorter than this are removed (s)."
    ),
    min_interval_duration_s: float = typer.Option(
        0.2, "--min-interval-duration-s", help="Weightless pieces and gaps shorter than this are removed (s)."
    ),
    load_share_threshold: float | None = typer.Option(
        None,
        "--load-share-threshold",
        help="Load rule: a foot supports above this share of the vertical load. "
        "Default: its own leg's mass share + 0.10 (G1: 0.316).",
    ),
    support_tolerance_m: float = typer.Option(
        0.01, "--support-tolerance-m", help="P(t) within this distance outside S(t) still counts as inside (m)."
    ),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile the inputs must be for."),
) -> None:
    """Label weightless intervals and weightless joints (the paper's auto-labelling) in robot motions."""
    from wmlabel import dataset as wds
    from wmlabel.annotate import AnnotateConfig
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.robots import get_profile
    from wmlabel.scene.resolve import load_given_scene
    from wmlabel.stages.annotate import annotate_file, check_annotate_input
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids
    from wmlabel.stages.output import ensure_writable

    profile = get_profile(robot)
    cfg = AnnotateConfig(
        contact_distance_m=contact_distance_m,
        min_contact_duration_s=min_contact_duration_s,
        min_interval_duration_s=min_interval_duration_s,
        support_rule=support_rule,
        load_share_threshold=load_share_threshold,
        support_tolerance_m=support_tolerance_m,
    )
    given_scene = load_given_scene(scene)  # a bad scene: one-line error, nothing written
    files = list(wds.iter_parquet_files(paths))
    if not files:
        raise InputError("no Parquet files found in the inputs")
    check_out_not_in_inputs(out, paths)
    # pre-flight: metadata of every file (cheap), so mismatches are reported before any work
    checked = run_each(files, lambda f: (f, check_annotate_input(f, profile, scene)), description="check")
    check_unique_clip_ids(checked.results)
    good = [f for f, _ in checked.results]
    if good:
        ensure_writable(out)
    replays: dict = {}
    batch = run_each(
        good,
        lambda f: annotate_file(f, out, profile, cfg, scene, given_scene=given_scene, replays=replays),
        description="annotate",
    )
    rows = _print_summaries([c.summary for c in batch.results], cfg, out)
    failures = checked.failures + batch.failures
    if failures:
        typer.echo(f"{len(failures)} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)


_COLUMNS = (
    "clip",
    "frames",
    "start frame (s)",
    "end frame (s)",
    "segments",
    "weightless %",
    "contact bodies",
    "joints ever weightless",
)


def _print_summaries(summaries: list[dict], cfg, out: Path) -> list[tuple]:
    """One table row per labelled clip (printed when there is one); returns the rows."""
    from wmlabel.tables import print_table

    rows = [
        (
            s["clip_id"],
            s["num_frames"],
            _fmt(s["interval_start_frame"], s["interval_start_s"]),
            _fmt(s["interval_end_frame"], s["interval_end_s"]),
            len(s["segments"]),
            f"{100 * s['weightless_fraction']:.1f}",
            ", ".join(s["contact_bodies"]) or "-",
            ", ".join(s["joints_ever_weightless"]) or "-",
        )
        for s in summaries
    ]
    if rows:
        print_table(f"annotate ({cfg.support_rule} rule, {cfg.contact_distance_m:g} m) → {out}", _COLUMNS, rows)
    return rows


def _fmt(frame, seconds) -> str:
    return "-" if frame is None else f"{frame} ({seconds:.2f})"
