from __future__ import annotations

import typer


def main(
    kind: str = typer.Argument(..., help="human_motion, robot_motion or labels."),
    markdown: bool = typer.Option(False, "--markdown", help="Print a Markdown table instead of the Arrow schema."),
) -> None:
    """Print a dataset schema (Arrow types for K = 23 joints, or Markdown)."""
    from wmlabel import dataset as wds

    if markdown:
        typer.echo(wds.schema_markdown(kind))
        return
    typer.echo(wds.load_schema(kind).arrow_schema({"K": 23, "J": 24}).to_string(show_schema_metadata=False))
