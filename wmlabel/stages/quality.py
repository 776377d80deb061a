"""Label quality of labels files (``wmlabel info LABELS``): :mod:`wmlabel.annotate.quality` on what a file holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.annotate.quality import SHORT_S, clip_quality


def file_quality(path: str | Path, short_s: float = SHORT_S) -> dict:
    """:func:`wmlabel.annotate.quality.clip_quality` of one labels file (validated as ``labels``), with ``file``."""
    table, md = wds.read_table(path, "labels")
    interval = np.asarray(table.column("weightless_interval").to_numpy(zero_copy_only=False), dtype=bool)
    bodies = table.column("contact_bodies").to_pylist()
    q = clip_quality(str(md["clip_id"]), float(md["fps"]), interval, bodies, md.get("scene"), short_s)
    return {**q, "file": str(path)}
