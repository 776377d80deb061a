from __future__ import annotations

from pathlib import Path

import typer


def main(
    path: Path = typer.Argument(..., help="A Parquet file written by wmlabel, or a folder of labels files."),
    stats: bool = typer.Option(
        False, "--stats", help="Label statistics of a labels file instead of its metadata (a folder always gets them)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Label statistics as JSON instead of tables."),
) -> None:
    """Print a file's metadata (schema, robot, joints, fps, provenance, stage history) as JSON; for labels (a folder,
    or a file with --stats) the label statistics per clip and over all: weightless share, intervals, shortest
    interval and gap, bodies in contact, scene boxes."""
    from wmlabel import dataset as wds
    from wmlabel.motion import metadata_json

    if path.is_dir() or stats:
        _label_stats(path, as_json)
        return
    wds.read_table(path)  # validates
    typer.echo(metadata_json(wds.read_metadata(path)))


def _label_stats(path: Path, as_json: bool) -> None:
    """Per-clip and dataset label statistics of the labels files at ``path``; exit 1 when a file failed."""
    import json

    from wmlabel import dataset as wds
    from wmlabel.annotate.quality import dataset_quality
    from wmlabel.cliutil import run_each
    from wmlabel.errors import InputError
    from wmlabel.stages.quality import file_quality

    files = list(wds.iter_parquet_files([path]))
    if not files:
        raise InputError(f"{path}: no Parquet files found")
    batch = run_each(files, file_quality, description="read")
    clips = batch.results
    total = dataset_quality(clips)
    if as_json:
        typer.echo(json.dumps({"clips": clips, "dataset": total}, indent=2))
    else:
        _print_tables(clips, total, path)
    if batch.failures:
        typer.echo(f"{len(batch.failures)} of {len(files)} file(s) failed", err=True)
        raise typer.Exit(1)


def _print_tables(clips: list[dict], total: dict, path: Path) -> None:
    from wmlabel.tables import print_table

    def sec(v):
        return "-" if v is None else f"{v:.2f}"

    rows = [
        (
            c["clip_id"] + (" *" if c["flicker"] else ""),
            f"{c['duration_s']:.1f}",
            f"{100 * c['weightless_fraction']:.1f}",
            c["intervals"],
            sec(c["shortest_interval_s"]),
            sec(c["shortest_gap_s"]),
            ", ".join(f"{b} {100 * s:.0f}%" for b, s in c["contact_bodies"].items()) or "-",
            ", ".join(f"{b['name']} {b['top_m']:.2f} m" for b in c["boxes"]) or "-",
        )
        for c in clips
    ]
    columns = ("clip", "s", "weightless %", "intervals", "shortest (s)", "shortest gap (s)", "contacts", "boxes")
    print_table(f"labels in {path} (* = an interval or gap < {total['short_s']:g} s)", columns, rows)
    print_table(
        "over all clips",
        ("clips", "s", "weightless %", "intervals", "none", "flickering", "shortest (s)", "shortest gap (s)", "boxes"),
        [
            (
                total["clips"],
                f"{total['duration_s']:.1f}",
                f"{100 * total['weightless_fraction']:.1f}",
                total["intervals"],
                len(total["clips_without_interval"]),
                len(total["flickering_clips"]),
                sec(total["shortest_interval_s"]),
                sec(total["shortest_gap_s"]),
                ", ".join(f"{k} ×{n}" for k, n in total["boxes"].items()) or "-",
            )
        ],
    )
