"""The ``wmtrain`` command: train and evaluate on ``labels`` datasets; commands live in ``wmtrain.commands``."""

from __future__ import annotations

from wmlabel.cliutil import make_app

COMMANDS = [
    ("fit", "wmtrain.commands.fit"),
    ("predict", "wmtrain.commands.predict"),
    ("export", "wmtrain.commands.export"),
    ("ppo", "wmtrain.commands.ppo"),
    ("play", "wmtrain.commands.play"),
    ("finetune", "wmtrain.commands.finetune"),
    ("eval", "wmtrain.commands.eval"),
]

app = make_app("wmtrain", "Train the weightlessness (WM) network and the G1 policies on weightless labels.", COMMANDS)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
