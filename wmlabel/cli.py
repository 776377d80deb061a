"""The ``wmlabel`` command: a thin layer over the library; each command lives in ``wmlabel.commands``."""

from __future__ import annotations

from wmlabel.cliutil import make_app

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

app = make_app(
    "wmlabel", "Human motion → labelled Unitree G1 motion for non-self-stabilizing motions (sit, lie, lean).", COMMANDS
)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
