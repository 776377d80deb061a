"""Per-trial records of the evaluation protocol, their summary into the paper's two tables, and trials.parquet."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmtrain.evaluate.conditions import conditions
from wmtrain.evaluate.metrics import METRIC_UNITS


@dataclass
class TrialRecord:
    """One row of ``trials.parquet``."""

    experiment: str
    kind: str
    run_dir: str
    task: str
    condition: str
    condition_index: int
    condition_value: float
    condition_unit: str
    trial: int
    seed: int
    success: bool
    fell: bool
    steps: int
    E_mpjpe: float
    E_mpjae: float
    E_mpjve: float
    E_root_p: float
    E_root_r: float
    E_root_v: float
    details: str  # JSON: the quantities the success decision used
    reference: str = ""  # the condition's reference: "<clip_id> in <scene name>"


def json_safe(d: dict) -> str:
    """``d`` as sorted JSON, numpy floats as floats."""
    return json.dumps({k: (float(v) if isinstance(v, (np.floating,)) else v) for k, v in d.items()}, sort_keys=True)


def summarize(records: list[TrialRecord], task: str) -> tuple[dict, dict]:
    """(tracking, success): experiment → {metric: mean over all trials of all conditions}, and
    experiment → [success rate of E¹, E², E³] (experiments in first-seen order)."""
    tracking: dict[str, dict[str, float]] = {}
    rates: dict[str, list[float]] = {}
    names = list(dict.fromkeys(r.experiment for r in records))
    n_cond = len(conditions(task))
    for name in names:
        rows = [r for r in records if r.experiment == name]
        tracking[name] = {m: float(np.mean([getattr(r, m) for r in rows])) for m in METRIC_UNITS}
        rates[name] = [
            float(np.mean([r.success for r in rows if r.condition_index == i]))
            if any(r.condition_index == i for r in rows)
            else float("nan")
            for i in range(n_cond)
        ]
    return tracking, rates


def write_records(records: list[TrialRecord], path: str | Path, metadata: dict | None = None) -> Path:
    """Per-trial records → one Parquet file (atomic)."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from wmlabel.dataset import atomic_write_bytes

    cols = {f: [getattr(r, f) for r in records] for f in TrialRecord.__dataclass_fields__}
    table = pa.table(cols)
    if metadata:
        table = table.replace_schema_metadata({b"wmtrain.eval": json.dumps(metadata, default=str).encode()})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def write_tables(out: Path, records: list[TrialRecord], task: str, settings: str) -> str:
    """The paper's two tables of ``records`` → OUT/{tracking,success}.{md,csv} and OUT/tables.md (returned)."""
    from wmlabel.dataset import atomic_write_text
    from wmtrain.evaluate import tables as tb

    tracking, rates = summarize(records, task)
    track_rows, succ_rows = tb.tracking_table_rows(tracking), tb.success_table_rows(rates)
    th, sh = tb.tracking_header(), tb.success_header([c.label for c in conditions(task)])
    atomic_write_text(out / "tracking.md", tb.to_markdown(th, track_rows))
    atomic_write_text(out / "tracking.csv", tb.to_csv(th, track_rows))
    atomic_write_text(out / "success.md", tb.to_markdown(sh, succ_rows, digits=2))
    atomic_write_text(out / "success.csv", tb.to_csv(sh, succ_rows))
    md = (
        f"# Evaluation: {task.replace('-', ' ')}\n\n{settings}\n\n"
        "## Tracking errors (mean over all trials of the three conditions)\n\n"
        + tb.to_markdown(th, track_rows)
        + "\n## Success rates\n\n"
        + tb.to_markdown(sh, succ_rows, digits=2)
    )
    atomic_write_text(out / "tables.md", md)
    return md
