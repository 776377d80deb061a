"""One module per ``wmtrain`` command; each defines ``main`` (typer signature) and is listed in ``wmtrain.cli``."""
