"""What a pipeline run did (:class:`RunSummary`), and its printed tables."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

from wmlabel.pipeline.config import STAGES
from wmlabel.pipeline.manifest import ERRORS_NAME
from wmlabel.pipeline.tasks import ClipOutcome, InputResult


@dataclass
class RunSummary:
    """What a run did: per clip outcomes, per stage counts and times, errors, where things are."""

    output_root: Path
    results: list[InputResult]
    wall_s: float
    executor: str
    workers: int
    write_error: str | None = None  # the output root could not take the run's records (full, read-only)
    not_run: int = 0  # inputs left out after the run stopped (an output folder that cannot be written)
    skipped_inputs: list[dict] = dataclasses.field(default_factory=list)  # {file, reason}: files with no motion

    @property
    def clips(self) -> list[ClipOutcome]:
        return [c for r in self.results for c in r.clips]

    @property
    def errors(self) -> list[dict]:
        return [e for r in self.results for e in r.errors]

    @property
    def failed(self) -> bool:
        return bool(self.errors) or self.write_error is not None or self.not_run > 0

    def stage_counts(self) -> dict[str, dict[str, int]]:
        counts = {s: {"done": 0, "skipped": 0, "failed": 0} for s in STAGES}
        for r in self.results:
            if not r.clips and r.errors:  # the input failed before yielding clips
                counts["retarget"]["failed"] += 1
            for c in r.clips:
                for s in STAGES:
                    st = c.status.get(s)
                    if st in counts[s]:
                        counts[s][st] += 1
        return counts

    def stage_time_s(self) -> dict[str, float]:
        return {s: sum(r.stage_time_s.get(s, 0.0) for r in self.results) for s in STAGES}

    def stage_cpu_s(self) -> dict[str, float]:
        """CPU seconds per stage, summed over workers (unlike the wall time, independent of other load)."""
        return {s: sum(r.stage_cpu_s.get(s, 0.0) for r in self.results) for s in STAGES}

    @property
    def frames(self) -> int:
        return sum(c.frames for c in self.clips)

    @property
    def weightless_fraction(self) -> float | None:
        labelled = [c for c in self.clips if c.weightless_fraction is not None]
        n = sum(c.frames for c in labelled)
        return sum(c.weightless_fraction * c.frames for c in labelled) / n if n else None

    def to_dict(self) -> dict:
        return {
            "output_root": str(self.output_root),
            "executor": self.executor,
            "workers": self.workers,
            "wall_s": self.wall_s,
            "stages": {
                s: {**self.stage_counts()[s], "time_s": self.stage_time_s()[s], "cpu_s": self.stage_cpu_s()[s]}
                for s in STAGES
            },
            "frames": self.frames,
            "weightless_fraction": self.weightless_fraction,
            "clips": [dataclasses.asdict(c) for c in self.clips],
            "errors": self.errors,
            "write_error": self.write_error,
            "not_run": self.not_run,
            "skipped_inputs": self.skipped_inputs,
            "failed": self.failed,
        }


def summary_rows(summary: RunSummary) -> tuple[list[str], list[list]]:
    """Per-stage table: stage, done, skipped, failed, time (s)."""
    counts, times = summary.stage_counts(), summary.stage_time_s()
    rows = [[s, counts[s]["done"], counts[s]["skipped"], counts[s]["failed"], round(times[s], 2)] for s in STAGES]
    return ["stage", "done", "skipped", "failed", "time (s)"], rows


def clip_rows(summary: RunSummary) -> tuple[list[str], list[list]]:
    cols = ["clip", "scene", "retarget", "smooth", "annotate", "frames", "weightless", "interval (s)"]
    rows = []
    for c in summary.clips:
        wf = "-" if c.weightless_fraction is None else f"{100 * c.weightless_fraction:.1f}%"
        iv = (
            "-"
            if not c.interval_s
            else f"{c.interval_s[0]:.2f}–{c.interval_s[1]:.2f}"
            + (f" (+{c.interval_count - 1} more)" if c.interval_count > 1 else "")
        )
        rows.append(
            [
                c.clip_id,
                c.scene or "-",
                c.status.get("retarget", "-"),
                c.status.get("smooth", "-"),
                c.status.get("annotate", "-"),
                c.frames,
                wf,
                iv,
            ]
        )
    return cols, rows


def print_summary(summary: RunSummary, file=None, max_clip_rows: int = 60) -> None:
    from wmlabel.tables import print_table

    if summary.clips and len(summary.clips) <= max_clip_rows:
        print_table("clips", *clip_rows(summary), file=file)
    cols, rows = summary_rows(summary)
    print_table("stages", cols, rows, file=file)
    wf = summary.weightless_fraction
    n_clips = len(summary.clips)
    n_failed = len({(e["file"], e.get("clip_id")) for e in summary.errors})
    n_done = sum(1 for c in summary.clips if c.status.get("annotate") == "done")
    n_skipped = sum(1 for c in summary.clips if all(c.status.get(s) == "skipped" for s in STAGES))
    line = (
        f"{n_clips} clip(s): {n_done} labelled now, {n_skipped} up to date (skipped), {n_failed} failed; "
        f"{summary.frames} frames, weightless {'-' if wf is None else f'{100 * wf:.1f}%'}; "
        f"{summary.wall_s:.1f} s wall ({summary.executor}, {summary.workers} worker(s)); output: {summary.output_root}"
    )
    print(line, file=file)
    if summary.skipped_inputs:
        first = summary.skipped_inputs[0]
        print(
            f"note: {len(summary.skipped_inputs)} file(s) with no motion skipped (e.g. {first['file']}: "
            f"{first['reason']}); listed in _summary.json",
            file=file,
        )
    if summary.not_run:
        print(f"{summary.not_run} input(s) not run: the run stopped at an output that cannot be written", file=file)
    if summary.errors:
        print_table(
            f"errors (also in {summary.output_root / ERRORS_NAME})",
            ["file", "clip", "stage", "error"],
            [[e["file"], e.get("clip_id") or "-", e["stage"], e["error"]] for e in summary.errors],
            file=file,
        )
    if summary.write_error:
        print(f"error: {summary.write_error}", file=file or sys.stderr)
