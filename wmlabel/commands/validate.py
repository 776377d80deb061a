from __future__ import annotations

from pathlib import Path

import typer


def main(paths: list[Path] = typer.Argument(..., help="Parquet files or dataset directories.")) -> None:
    """Check that files match their schema and metadata; print one line per file."""
    from wmlabel import dataset as wds
    from wmlabel.errors import SchemaError

    bad = 0
    for f in wds.iter_parquet_files(paths):
        try:
            table, md = wds.read_table(f)
            typer.echo(
                f"ok  {f}  {md['schema']} {md['schema_version']}  {table.num_rows} frames  robot={md.get('robot')}  "
                f"fps={md['fps']:g}"
            )
        except SchemaError as exc:
            bad += 1
            typer.echo(f"bad {exc}", err=True)
    if bad:
        raise typer.Exit(1)
