"""The run: ingest + retarget → smooth → annotate over every input file, resumable and incremental.

Work unit: one input file (it may hold several clips); ``process.process_input`` runs it in a
worker, the parent records each result as it arrives: ``_errors.jsonl`` (this run's failures), one
manifest line per finished input (``manifest``), and at the end ``_summary.json``. Every output has
a key (``keys``); a stage is skipped when its key is unchanged and its output exists, so changing the
smooth window reruns smooth and annotate but not the retarget, and editing a scene file reruns only
annotate. A clip that fails at some stage is recorded, its stale outputs from that stage on are
removed, and the run goes on; an output folder that cannot be written (disk full, read-only) stops
the run, which still prints its summary.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

from wmlabel.errors import WeightlessError
from wmlabel.pipeline.config import STAGES, PipelineConfig
from wmlabel.pipeline.keys import annotate_key, retarget_key, scene_identity, scene_label, scene_spec_for, smooth_key
from wmlabel.pipeline.manifest import (
    ERRORS_NAME,
    MANIFEST_NAME,
    SUMMARY_NAME,
    append_line,
    clean_temp_files,
    compact_manifest,
    manifest_entry,
    now_utc,
)
from wmlabel.pipeline.process import process_input, up_to_date
from wmlabel.pipeline.summary import RunSummary
from wmlabel.pipeline.tasks import ClipOutcome, InputResult, InputTask
from wmlabel.stages.output import OutputError, is_output_oserror, json_default


class _StopRun(Exception):
    """Raised from the result callback to stop the executor: the output folder cannot be written."""


def fully_up_to_date(task: InputTask) -> InputResult | None:
    """The result of an input whose every output is current, computed without starting a worker."""
    prior = task.prior
    if not prior or prior.get("sha256") != task.input_sha256 or not prior.get("clips"):
        return None
    rkey = retarget_key(task)
    res = InputResult(
        input_path=task.input_path, input_sha256=task.input_sha256, retarget_key=rkey, manifest_key=task.manifest_key
    )
    for clip_id, rec in prior["clips"].items():
        skey = smooth_key(rkey, clip_id, task)
        spec = scene_spec_for(task, clip_id)
        try:
            akey = annotate_key(skey, scene_identity(spec), task)
        except OSError:  # a scene file that cannot be read: the worker runs the clip and records the failure
            return None
        keys = {"retarget": rkey, "smooth": skey, "annotate": akey}
        if not all(up_to_date(task, clip_id, s, keys[s]) for s in STAGES):
            return None
        res.clips.append(
            ClipOutcome(
                clip_id=clip_id,
                status={s: "skipped" for s in STAGES},
                keys=keys,
                outputs={s: rec[s]["output"] for s in STAGES},
                frames=int(rec.get("frames", 0)),
                weightless_fraction=rec.get("weightless_fraction"),
                interval_s=rec.get("interval_s"),
                interval_count=int(rec.get("interval_count", 1 if rec.get("interval_s") else 0)),
                scene=scene_label(spec),
            )
        )
    return res


class _Records:
    """The parent's writes under the output root; the first one that fails is kept, not raised, so the
    run can still stop cleanly and print its summary."""

    def __init__(self, root: Path):
        self.root = root
        self.write_error: str | None = None

    def write(self, fn: Callable, *args) -> None:
        if self.write_error is not None:
            return
        try:
            fn(*args)
        except OutputError as exc:
            self.write_error = str(exc)
        except OSError as exc:
            if not is_output_oserror(exc):
                raise
            self.write_error = str(OutputError(self.root, exc.strerror or type(exc).__name__))


def run_pipeline(
    config: PipelineConfig,
    *,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    show_progress: bool = True,
    on_result: Callable[[InputResult], None] | None = None,
) -> RunSummary:
    """Run a pipeline; returns the summary (``summary.failed`` says whether anything failed).

    The output root gets one dataset directory per stage (``retarget/``, ``smooth/``, ``labels/``), the
    manifest, ``_errors.jsonl`` (this run's failures) and ``_summary.json``. Raises InputError when
    the inputs match nothing or two inputs would write the same clip, OutputError when the output
    root cannot be written at all.
    """
    from wmlabel.dataset import atomic_write_text
    from wmlabel.pipeline.executors import check_executor, get_executor
    from wmlabel.stages.output import ensure_writable

    t_start = time.perf_counter()
    check_executor(executor, address)
    created = not Path(config.output_root).exists()
    root = ensure_writable(Path(config.output_root))
    clean_temp_files(root)
    records = _Records(root)
    errors_path, manifest_path = root / ERRORS_NAME, root / MANIFEST_NAME
    skipped: list[dict] = []  # files with no motion (an AMASS subject's shape.npz)
    tasks = _prepare(config, root, created, skipped)
    records.write(atomic_write_text, errors_path, "")
    results: list[InputResult] = []

    def record(res: InputResult, from_worker: bool = True) -> None:
        results.append(res)
        for e in res.errors:
            records.write(append_line, errors_path, {**e, "time_utc": now_utc()})
        if from_worker:  # an input that was fully up to date keeps its manifest entry as it is
            entry = manifest_entry(res)
            records.write(
                append_line, manifest_path, entry if entry["clips"] else {"input": entry["input"], "removed": True}
            )
        if on_result is not None:
            on_result(res)
        if records.write_error is None:
            records.write_error = next((e["error"] for e in res.errors if e.get("output_error")), None)
        if records.write_error is not None and from_worker:
            raise _StopRun

    pending = []
    for t in tasks:
        done = fully_up_to_date(t)
        if done is not None:
            record(done, from_worker=False)
        else:
            pending.append(t)
    n_workers = workers or max(1, min(len(pending), os.cpu_count() or 1))
    ex = get_executor(executor, workers=n_workers, address=address)
    if pending:
        _run_pending(ex, pending, record, show_progress, f"{config.name}: {len(pending)} input(s)")
    records.write(compact_manifest, manifest_path)
    order = {t.input_path: i for i, t in enumerate(tasks)}
    results.sort(key=lambda r: order.get(r.input_path, 0))
    summary = RunSummary(
        output_root=root,
        results=results,
        wall_s=time.perf_counter() - t_start,
        executor=executor,
        workers=n_workers,
        not_run=len(tasks) - len(results),
        write_error=records.write_error,
        skipped_inputs=skipped,
    )
    records.write(atomic_write_text, root / SUMMARY_NAME, json.dumps(summary.to_dict(), indent=2, default=json_default))
    summary.write_error = records.write_error
    return summary


def _prepare(config: PipelineConfig, root: Path, created: bool, skipped: list[dict]) -> list[InputTask]:
    """The run's tasks (``skipped`` gets the files with no motion); a refused run leaves no empty output folder."""
    from wmlabel.pipeline.inputs import prepare_tasks
    from wmlabel.stages.output import writing

    try:
        with writing(root):  # the demo's inputs are generated under the output root
            return prepare_tasks(config, skipped)
    except WeightlessError:
        if created and not any(root.iterdir()):
            root.rmdir()
        raise


def crashed_result(task: InputTask, reason: str) -> InputResult:
    """The result of an input whose worker process died: one error naming the input, nothing written for it."""
    return InputResult(
        input_path=task.input_path,
        input_sha256=task.input_sha256,
        errors=[{"file": task.input_path, "clip_id": None, "stage": "worker", "error": reason}],
        manifest_key=task.manifest_key,
    )


def _run_pending(ex, pending: list[InputTask], record: Callable, show_progress: bool, description: str) -> None:
    """``process_input`` on every pending input through the executor ``ex``, each result recorded as it arrives;
    SIGTERM is handled like Ctrl-C, and a record that finds the output folder unwritable ends the map."""
    from wmlabel.pipeline.executors import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            ex.map(process_input, pending, record, show_progress=show_progress, description=description,
                   on_crash=crashed_result)
    except _StopRun:
        pass
