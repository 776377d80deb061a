"""Pool tasks for the executor tests, in a module of their own: spawned workers import only this (fast)."""

from __future__ import annotations

import os


def die_on_bad(task):
    """Return ``task``; for the input 'bad', kill the worker process itself (what an out-of-memory kill does)."""
    if task == "bad":
        os._exit(9)
    return task
