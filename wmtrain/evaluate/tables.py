"""The paper's two result tables (tracking errors; success rates) as Markdown and CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence

from wmtrain.evaluate.metrics import METRIC_UNITS

METRICS = tuple(METRIC_UNITS)


def tracking_table_rows(results: Mapping[str, Mapping[str, float]]) -> list[list]:
    """results: experiment name → {metric: value}. Rows in insertion order."""
    return [[name] + [vals.get(m, float("nan")) for m in METRICS] for name, vals in results.items()]


def success_table_rows(results: Mapping[str, Sequence[float]]) -> list[list]:
    """results: experiment name → success rate per condition (E¹_succ, E²_succ, E³_succ)."""
    return [[name] + list(rates) for name, rates in results.items()]


def to_markdown(header: Sequence[str], rows: Sequence[Sequence], digits: int = 4) -> str:
    def fmt(v):
        return f"{v:.{digits}f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def to_csv(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def tracking_header() -> list[str]:
    return ["experiment"] + [f"{m} ({METRIC_UNITS[m]})" for m in METRICS]


def success_header(conditions: Sequence[str]) -> list[str]:
    return ["experiment"] + [f"E{i + 1}_succ ({c})" for i, c in enumerate(conditions)]
