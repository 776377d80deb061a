"""The ``wmtrain`` command: train and evaluate on ``labels`` datasets; commands live in ``wmtrain.commands``."""

from __future__ import annotations

from typing import Optional

import typer

from wmlabel.cliutil import register_commands, version_callback

app = typer.Typer(
    name="wmtrain",
    help="Train the weightlessness (WM) network and the G1 policies on weightless labels.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

COMMANDS = [
    ("fit", "wmtrain.commands.fit"),
    ("predict", "wmtrain.commands.predict"),
    ("export", "wmtrain.commands.export"),
    ("ppo", "wmtrain.commands.ppo"),
    ("play", "wmtrain.commands.play"),
    ("finetune", "wmtrain.commands.finetune"),
    ("eval", "wmtrain.commands.eval"),
]


@app.callback()
def _root(version: Optional[bool] = typer.Option(None, "--version", callback=version_callback, is_eager=True, help="Print the version and exit.")) -> None:
    """Train the weightlessness (WM) network and the G1 policies on weightless labels."""


register_commands(app, COMMANDS)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
