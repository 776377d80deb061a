"""One module per ``wmlabel`` command; each defines ``main`` (typer signature) and is listed in ``wmlabel.cli``."""
