"""Errors the toolkit raises for bad input. The CLIs print them as one line and exit non-zero."""

from __future__ import annotations

from pathlib import Path


class WeightlessError(Exception):
    """Base class: an error whose message is fit to show a user on one line."""


class InputError(WeightlessError):
    """A file or parameter is unusable. The message names the file (when there is one) and the problem."""

    def __init__(self, problem: str, path: str | Path | None = None):
        self.path = None if path is None else Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path is not None else problem)


class SchemaError(InputError):
    """A table or file does not match its Arrow schema or metadata."""
