"""``wmlabel scene infer FILES --out scene.toml``: fit a scene (seat, back, wall boxes) to robot motions.

Not a top-level command of its own: ``wmlabel scene`` (``wmlabel/commands/scene.py``) delegates its
``infer`` action here (:func:`infer_files`); :func:`main` is the same entry with its own options for
a direct call.
"""

from __future__ import annotations

from pathlib import Path

import typer

SCENE_SUFFIXES = (".toml", ".json")


def infer_files(paths: list[Path], out: Path, *, robot: str = "g1_23dof", config=None) -> int:
    """Infer a scene per robot_motion (or labels) file in ``paths`` and write it.

    ``out``: a ``.toml``/``.json`` scene file when there is one clip; otherwise a directory that gets
    ``<clip_id>.scene.toml`` per clip. Each scene gets a report ``<out dir>/_reports/<clip_id>.scene_infer.json``
    (every candidate with its evidence, accepted or not). Returns the number of files that failed
    (reported and skipped; nothing partial is written for them)."""
    from wmlabel import dataset as wds
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.robots import get_profile
    from wmlabel.stages.batch import check_out_not_in_inputs, check_unique_clip_ids, parquet_clip_ids
    from wmlabel.stages.output import ensure_writable
    from wmlabel.stages.scene_infer import infer_scene_file
    from wmlabel.tables import print_table

    profile = get_profile(robot)
    files = list(wds.iter_parquet_files(paths))
    if not files:
        raise InputError("no Parquet files found in the inputs")
    single_file = out.suffix.lower() in SCENE_SUFFIXES
    if single_file and len(files) > 1:
        raise InputError(f"{len(files)} clips but --out names one scene file; give a directory", out)
    out_dir = out.parent if single_file else out
    if not single_file:
        check_out_not_in_inputs(out_dir, paths)
    check_unique_clip_ids(parquet_clip_ids(files))

    def one(f: Path):
        clip_id = wds.read_metadata(f).get("clip_id", f.stem)
        target = out if single_file else wds.clip_path(out_dir, f"{clip_id}").with_suffix(".scene.toml")
        ensure_writable(out_dir)
        return infer_scene_file(f, target, profile, config)

    batch = run_each(files, one, description="scene infer")
    rows = []
    for res in batch.results:
        for r in res.candidates:
            rows.append(
                (
                    res.clip_id,
                    r["role"],
                    r.get("name", "-") if r["accepted"] else "-",
                    r["body"],
                    f"{r['start_s']:.2f}",
                    f"{r['duration_s']:.2f}",
                    _num(r.get("residual_m")),
                    f"{r.get('confidence', 0.0):.2f}",
                    "yes" if r["accepted"] else r.get("reason", ""),
                )
            )
        typer.echo(f"wrote {res.scene_file} ({len(res.scene.boxes)} inferred boxes)")
    if rows:
        print_table(
            "scene inference candidates",
            ["clip", "role", "box", "body", "start s", "duration s", "residual m", "confidence", "used"],
            rows,
        )
    return len(batch.failures)


def _num(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def main(
    paths: list[Path] = typer.Argument(..., help="robot_motion (or labels) Parquet files or dataset directories."),
    out: Path = typer.Option(
        ..., "--out", help="Scene file (.toml/.json) for one clip, else a directory (<clip_id>.scene.toml each)."
    ),
    confidence_threshold: float | None = typer.Option(
        None, "--confidence-threshold", help="Boxes below this confidence are reported, not used (default 0.5)."
    ),
    rest_speed_threshold_m_s: float | None = typer.Option(
        None, "--rest-speed-threshold-m-s", help="A body rests below this speed (m/s, default 0.05)."
    ),
    min_rest_duration_s: float | None = typer.Option(
        None, "--min-rest-duration-s", help="Shortest rest that counts (s, default 0.4)."
    ),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile the inputs must be for."),
) -> None:
    """Infer supporting boxes (seat, back, wall) from where robot motions rest; write scene files."""
    from wmlabel.scene.infer import InferConfig

    overrides = {
        k: v
        for k, v in (
            ("confidence_threshold", confidence_threshold),
            ("rest_speed_threshold_m_s", rest_speed_threshold_m_s),
            ("min_rest_duration_s", min_rest_duration_s),
        )
        if v is not None
    }
    bad = infer_files(list(paths), out, robot=robot, config=InferConfig(**overrides))
    if bad:
        typer.echo(f"{bad} file(s) failed", err=True)
        raise typer.Exit(1)
