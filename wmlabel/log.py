"""The toolkit's one warnings channel: :func:`warn` issues a :class:`WeightlessWarning` through ``warnings``.

Python shows warnings on stderr, so a warning never mixes with a command's output on stdout; tests catch them
with ``pytest.warns(WeightlessWarning)`` and callers can silence or collect them with ``warnings`` filters. A
warning of this category is shown as one line, ``warning: <message>``, without the source line Python adds by
default; the filter shows each distinct message once per place it is issued from.
"""

from __future__ import annotations

import warnings


class WeightlessWarning(UserWarning):
    """Something worth a user's attention that does not stop the work (an assumption made, data dropped)."""


def warn(message: str, *, category: type[WeightlessWarning] = WeightlessWarning, stacklevel: int = 2) -> None:
    """Issue ``message`` as a warning of ``category`` (a :class:`WeightlessWarning` subclass), attributed to the
    caller's caller at the default ``stacklevel``."""
    warnings.warn(message, category, stacklevel=stacklevel + 1)


_default_format = warnings.formatwarning


def _format(message, category, filename, lineno, line=None) -> str:
    if isinstance(category, type) and issubclass(category, WeightlessWarning):
        return f"warning: {message}\n"
    return _default_format(message, category, filename, lineno, line)


warnings.formatwarning = _format

__all__ = ["WeightlessWarning", "warn"]
