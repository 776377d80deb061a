"""Shared pieces of the command-line tools: command registration, one-line errors, the per-file batch loop (with
the progress bar of :mod:`wmlabel.progress`); ``print_table`` is :func:`wmlabel.tables.print_table`."""

from __future__ import annotations

import functools
import importlib
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import typer

from wmlabel.errors import WeightlessError
from wmlabel.stages.output import FILE_IN_THE_WAY, file_in_the_way, is_output_oserror
from wmlabel.tables import print_table


def one_line_errors(fn: Callable) -> Callable:
    """Turn a WeightlessError (bad input) into ``error: <file>: <problem>`` on stderr and exit code 1;
    likewise an OSError of a folder that cannot be written: ``error: <folder>: cannot write (<reason>)``."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except WeightlessError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None
        except (FileExistsError, NotADirectoryError) as exc:
            # a folder made on the way to an output where a file already is (an --out naming a file)
            blocker = file_in_the_way(exc.filename) if exc.filename else None
            if blocker is None:
                raise
            typer.echo(f"error: {blocker}: cannot write ({FILE_IN_THE_WAY})", err=True)
            raise typer.Exit(1) from None
        except OSError as exc:
            if not is_output_oserror(exc) or not exc.filename:
                raise
            where = Path(exc.filename)
            folder = where if where.is_dir() else where.parent
            typer.echo(f"error: {folder}: cannot write ({exc.strerror})", err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            typer.echo("interrupted: finished outputs are kept, no partial file was written", err=True)
            raise typer.Exit(130) from None

    return wrapper


def register_commands(app: typer.Typer, commands: Sequence[tuple[str, str]]) -> None:
    """Add ``module.main`` of each (name, module) as a command; modules not yet present are left out."""
    for name, module_name in commands:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        doc = (module.main.__doc__ or "").strip().splitlines()
        app.command(name, help=(module.main.__doc__ or "").strip() or None, short_help=doc[0] if doc else None)(
            one_line_errors(module.main)
        )


def make_app(name: str, help_text: str, commands: Sequence[tuple[str, str]]) -> typer.Typer:
    """A typer app with ``--version`` and the given (name, module) commands."""
    app = typer.Typer(
        name=name, help=help_text, no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False
    )

    @app.callback()
    def _root(
        version: bool = typer.Option(
            False, "--version", callback=version_callback, is_eager=True, help="Print the version and exit."
        ),
    ) -> None:
        pass

    _root.__doc__ = help_text
    register_commands(app, commands)
    return app


def version_callback(value: bool) -> None:
    if value:
        from wmlabel import __version__

        typer.echo(f"weightless {__version__}")
        raise typer.Exit()


def reissue_warnings(caught: Sequence[warnings.WarningMessage]) -> None:
    """Issue warnings recorded by ``warnings.catch_warnings(record=True)`` again, through the one warnings channel
    (:func:`wmlabel.log.warn`: one line on stderr); a :class:`~wmlabel.log.WeightlessWarning` keeps its category.

    A command records the warnings of one file while it works on it, so that they come out only for a file that is
    then written, and each one is shown even when an earlier file gave the same text."""
    from wmlabel.log import WeightlessWarning, warn

    for w in caught:
        category = w.category if issubclass(w.category, WeightlessWarning) else WeightlessWarning
        with warnings.catch_warnings():
            warnings.simplefilter("always", category)
            warn(str(w.message), category=category)


@dataclass
class BatchOutcome:
    """What a batch did: one result per file that succeeded, one message per file that failed."""

    results: list[Any] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)


def run_each(
    items: Sequence,
    fn: Callable[[Any], Any],
    *,
    description: str,
    path_of: Callable[[Any], Any] = lambda x: x,
    show: Callable[[str], None] | None = None,
) -> BatchOutcome:
    """Call ``fn`` on every item; a failing item prints ``error: FILE: problem (skipped)`` and the loop goes on.

    An output-folder failure (:class:`OutputError`: the stages wrap their writes in
    ``output.writing``) ends the batch; Ctrl-C ends it too. An input that cannot be read is the
    input's failure, not the output's."""
    from wmlabel.progress import track
    from wmlabel.stages.batch import file_error_line
    from wmlabel.stages.output import OutputError

    show = show or (lambda line: typer.echo(line, err=True))
    outcome = BatchOutcome()
    for item in track(items, description=description):
        try:
            outcome.results.append(fn(item))
        except OutputError:
            raise
        except Exception as exc:
            line = file_error_line(exc, path_of(item))
            outcome.failures.append(line)
            show(f"error: {line} (skipped)")
    return outcome


__all__ = [
    "BatchOutcome",
    "make_app",
    "one_line_errors",
    "print_table",
    "register_commands",
    "reissue_warnings",
    "run_each",
]
