"""weightless data pipeline: human motion → G1 robot motion → weightlessness labels.

Stages are library functions (``wmlabel.retarget``, ``wmlabel.smooth``, ``wmlabel.annotate``)
wrapped by the ``wmlabel`` command. See ``docs/architecture.md``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("weightless")
except PackageNotFoundError:  # running from a source checkout
    __version__ = "0.1.0"
