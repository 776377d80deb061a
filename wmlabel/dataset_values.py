"""Value checks on a dataset table, beside the schema checks of ``wmlabel.dataset``: time that runs forward and
floating-point columns without NaN or infinity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from wmlabel.errors import SchemaError


def check_time_column(table: pa.Table, path: str | Path | None = None) -> None:
    """``time_s`` (every schema has it) must be finite and strictly increasing: a clip whose time goes backwards or
    stands still is refused by every reader."""
    if "time_s" not in table.column_names or table.num_rows < 1:
        return
    t = table.column("time_s").to_numpy()
    if not np.all(np.isfinite(t)):
        raise SchemaError(f"column 'time_s' has non-finite values (first at row {int(np.argmin(np.isfinite(t)))})",
                          path)
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise SchemaError(
            f"column 'time_s' is not strictly increasing (row {i + 1}: {t[i + 1]:g} s after {t[i]:g} s)", path
        )


def check_finite_values(table: pa.Table, path: str | Path | None = None) -> None:
    """Every floating-point value of every column (lists included) is finite; SchemaError naming the first column
    with a NaN or an infinity."""
    for name in table.column_names:
        arr = table.column(name).combine_chunks()
        while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
            arr = arr.flatten()
        if not pa.types.is_floating(arr.type):
            continue
        values = arr.to_numpy(zero_copy_only=False)
        bad = ~np.isfinite(values)
        if bad.any():
            raise SchemaError(f"column '{name}' has {int(bad.sum())} non-finite value(s) (NaN or infinity)", path)
