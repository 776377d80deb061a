"""The toolkit's one progress bar (rich), drawn on stderr and only when stderr is a terminal.

Two forms of the same bar: :func:`track` wraps an iterable, :func:`progress_bar` is a context manager that yields
an ``advance(n=1)`` function for work that completes out of order (process pools, epochs). Columns: description,
bar, done/total, elapsed, remaining. The bar is transient (gone when the work ends), so logs and tables printed
after it stay clean.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

T = TypeVar("T")


def _bar(show: bool):
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True, soft_wrap=True)
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        transient=True,
        console=console,
        disable=not (show and sys.stderr.isatty()),
    )


@contextmanager
def progress_bar(total: int | None, description: str = "", *, show: bool = True) -> Iterator[Callable[..., None]]:
    """``with progress_bar(n, "annotate") as advance: ... advance()``; silent when ``show`` is false or stderr is
    not a terminal."""
    bar = _bar(show)
    with bar:
        task = bar.add_task(description, total=total)

        def advance(n: int = 1) -> None:
            bar.advance(task, n)

        yield advance


def track(iterable: Iterable[T], total: int | None = None, description: str = "", *, show: bool = True) -> Iterator[T]:
    """Iterate ``iterable`` with a progress bar (``total`` defaults to ``len(iterable)`` where it has one)."""
    if total is None and hasattr(iterable, "__len__"):
        total = len(iterable)  # type: ignore[arg-type]
    with progress_bar(total, description, show=show) as advance:
        for item in iterable:
            yield item
            advance()


__all__ = ["progress_bar", "track"]
