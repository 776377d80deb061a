"""Reading TOML files with the project's one-line errors (config, profile and pipeline files)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from wmlabel.errors import InputError


def read_toml(path: str | Path, what: str = "file") -> dict:
    """Parse a TOML file; a missing, unreadable or invalid file is an InputError naming it."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{what} not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} ({exc})", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", path) from None
