from __future__ import annotations

from pathlib import Path

import typer


def main(
    path: Path = typer.Argument(..., help="A labels file (or any motion file) or a dataset directory."),
    out: Path = typer.Option(..., "--out", help="The PNG to write, e.g. labels.png."),
    clip: str | None = typer.Option(
        None, "--clip", help="Clip id to plot (needed when the directory holds several clips)."
    ),
    title: str | None = typer.Option(None, "--title", help="Figure title (default: clip id, interval, frames)."),
) -> None:
    """Draw a static PNG of a clip's labels: weightless interval, per-joint states, contacts, CoM.

    For a labels file the figure shows, against time, the interval I, whether P(t) lies in S(t), each
    joint's state (active blue, weightless red; A(t) shown faintly outside I), the contact bodies and
    the CoM/root heights. A file without labels gets a figure of its joint angles and root height.
    """
    from wmlabel.errors import InputError
    from wmlabel.viz.plot import plot_file

    if out.suffix.lower() != ".png":
        raise InputError("the figure must be written to a .png file", out)
    written = plot_file(path, out, clip=clip, title=title)
    typer.echo(f"wrote {written}")
