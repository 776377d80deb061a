"""Inspection of any stage's output: rerun recordings (``wmlabel.viz.rerun``) and static matplotlib
figures (``wmlabel.viz.plot``). Import the submodule you need; rerun and matplotlib load lazily."""

import os


def default_file_mode() -> int:
    """The mode a plain ``open()`` would give a new file under the current umask (atomic writes go
    through ``mkstemp``, whose files are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask
