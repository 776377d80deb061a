"""The toolkit's one warnings channel: :func:`warn` issues a :class:`WeightlessWarning` through ``warnings``.

Python shows warnings on stderr, so a warning never mixes with a command's output on stdout; tests catch them
with ``pytest.warns(WeightlessWarning)`` and callers can silence or collect them with ``warnings`` filters. A
warning of this category is shown as one line, ``warning: <message>``, without the source line Python adds by
default; the filter shows each distinct message once per place it is issued from.
"""

from __future__ import annotations

import contextlib
import logging
import re
import warnings
from collections.abc import Iterator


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


class _DropMatching(logging.Filter):
    def __init__(self, pattern: str):
        super().__init__()
        self.pattern = re.compile(pattern)

    def filter(self, record: logging.LogRecord) -> bool:
        return not self.pattern.search(record.getMessage())


@contextlib.contextmanager
def drop_log_records(logger_name: str, pattern: str) -> Iterator[None]:
    """While the block runs, drop the records of a library's logger whose message matches ``pattern`` (lines that
    are about the library's own optional parts, not about the user's work); every other record still comes out."""
    logger = logging.getLogger(logger_name)
    dropped = _DropMatching(pattern)
    logger.addFilter(dropped)
    try:
        yield
    finally:
        logger.removeFilter(dropped)


#: torch's ONNX exporter logs one line per torchvision operator it cannot register when torchvision is absent;
#: our networks use none of them
ONNX_TORCHVISION_NOTES = ("torch.onnx._internal.exporter._registration", r"^torchvision is not installed\b")

__all__ = ["ONNX_TORCHVISION_NOTES", "WeightlessWarning", "drop_log_records", "warn"]
