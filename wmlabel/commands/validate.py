from __future__ import annotations

from pathlib import Path

import typer


def main(paths: list[Path] = typer.Argument(..., help="Parquet files or dataset directories.")) -> None:
    """Check that files match their schema and metadata, that time_s increases and that every value is finite;
    print one line per file (``ok FILE ...`` or ``error: FILE: problem``)."""
    from wmlabel import dataset as wds
    from wmlabel.dataset_values import check_finite_values
    from wmlabel.errors import SchemaError, WeightlessError

    bad = 0
    for f in wds.iter_parquet_files(paths):
        try:
            table, md = wds.read_table(f)
            check_finite_values(table, f)
            if table.num_rows == 0:
                raise SchemaError("has no frames (0 rows)", f)
            typer.echo(
                f"ok  {f}  {md['schema']} {md['schema_version']}  {table.num_rows} frames  robot={md.get('robot')}  "
                f"fps={md['fps']:g}"
            )
        except WeightlessError as exc:
            bad += 1
            typer.echo(f"error: {exc}", err=True)
    if bad:
        typer.echo(f"{bad} file(s) failed validation", err=True)
        raise typer.Exit(1)
