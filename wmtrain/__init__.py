"""weightless trainer: the WM network (LSTM), PPO imitation, WM fine-tuning and evaluation.

Reads only the ``labels`` datasets that ``wmlabel`` writes.
"""

from wmlabel import __version__

__all__ = ["__version__"]
