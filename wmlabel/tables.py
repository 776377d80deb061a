"""The toolkit's one table printer (rich): a titled table on stdout, plain text when stdout is not a terminal.

Used by the commands for their per-clip tables and by the pipeline for its run summary; floats are shown with four
significant digits.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence


def print_table(title: str, columns: Sequence[str], rows: Iterable[Sequence], file=None) -> None:
    """A rich table on stdout (plain text when not a terminal)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for c in columns:
        table.add_column(str(c))
    for r in rows:
        table.add_row(*[_fmt(v) for v in r])
    Console(file=file or sys.stdout, width=200).print(table)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


__all__ = ["print_table"]
