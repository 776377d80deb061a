from __future__ import annotations

from pathlib import Path

import typer


def main(path: Path = typer.Argument(..., help="A Parquet file written by wmlabel.")) -> None:
    """Print a file's metadata (schema, robot, joints, fps, provenance, stage history) as JSON."""
    from wmlabel import dataset as wds
    from wmlabel.motion import metadata_json

    wds.read_table(path)  # validates
    typer.echo(metadata_json(wds.read_metadata(path)))
