"""The ``wmlabel`` command: a thin layer over the library; each command lives in ``wmlabel.commands``."""

from __future__ import annotations

from typing import Optional

import typer

from wmlabel.cliutil import register_commands, version_callback

app = typer.Typer(
    name="wmlabel",
    help="Human motion → labelled Unitree G1 motion for non-self-stabilizing motions (sit, lie, lean).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

COMMANDS = [
    ("demo", "wmlabel.commands.demo"),
    ("run", "wmlabel.commands.run"),
    ("ingest", "wmlabel.commands.ingest"),
    ("retarget", "wmlabel.commands.retarget"),
    ("smooth", "wmlabel.commands.smooth"),
    ("annotate", "wmlabel.commands.annotate"),
    ("view", "wmlabel.commands.view"),
    ("plot", "wmlabel.commands.plot"),
    ("export", "wmlabel.commands.export"),
    ("import", "wmlabel.commands.import_"),
    ("scene", "wmlabel.commands.scene"),
    ("schema", "wmlabel.commands.schema"),
    ("validate", "wmlabel.commands.validate"),
    ("info", "wmlabel.commands.info"),
    ("robots", "wmlabel.commands.robots"),
]


@app.callback()
def _root(version: Optional[bool] = typer.Option(None, "--version", callback=version_callback, is_eager=True, help="Print the version and exit.")) -> None:
    """Human motion → labelled Unitree G1 motion for non-self-stabilizing motions (sit, lie, lean)."""


register_commands(app, COMMANDS)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
