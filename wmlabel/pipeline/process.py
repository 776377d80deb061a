"""The stage code of one pipeline input: ingest + retarget → smooth → annotate, skipping what is up to date.

:func:`process_input` is what both executors (process pool, Ray) run; it calls the same stage
runners as the single-stage commands (``wmlabel.stages``), each stage reading the previous one's
file, so a pipeline output is the file the command would write. A clip that fails at a stage gets
an error record, its stale outputs from that stage on are removed, and the other clips go on.
"""

from __future__ import annotations

import time
from pathlib import Path

from wmlabel.pipeline.config import STAGE_DIRS, STAGES, make_stage_config
from wmlabel.pipeline.keys import annotate_key, retarget_key, scene_identity, scene_label, scene_spec_for, smooth_key
from wmlabel.pipeline.tasks import ClipOutcome, InputResult, InputTask
from wmlabel.stages.batch import error_text
from wmlabel.stages.output import OutputError, report_path


def stage_dir(task: InputTask, stage: str) -> Path:
    return Path(task.output_root) / STAGE_DIRS[stage]


def out_path(task: InputTask, stage: str, clip_id: str) -> Path:
    from wmlabel.dataset import clip_path

    return clip_path(stage_dir(task, stage), clip_id)


#: the reports each stage writes beside its output (removed with it)
_REPORTS = {"retarget": ("retarget",), "smooth": ("smooth",), "annotate": ("annotate", "scene_infer")}


def remove_outputs(task: InputTask, clip_id: str, from_stage: str) -> None:
    """Delete a clip's outputs from ``from_stage`` on (they no longer match their inputs)."""
    for s in STAGES[STAGES.index(from_stage) :]:
        out_path(task, s, clip_id).unlink(missing_ok=True)
        for r in _REPORTS[s]:
            report_path(stage_dir(task, s), clip_id, r).unlink(missing_ok=True)


def stage_error(task: InputTask, clip_id: str | None, stage: str, exc: BaseException) -> dict:
    """The error record of a failed stage; ``output_error`` marks an output folder that cannot be
    written (the run stops: every later clip would fail the same way)."""
    err = {"file": task.input_path, "clip_id": clip_id, "stage": stage, "error": error_text(exc)}
    if isinstance(exc, OutputError):
        err["output_error"] = True
    return err


def _prior_clip(task: InputTask, clip_id: str) -> dict:
    return ((task.prior or {}).get("clips") or {}).get(clip_id) or {}


def up_to_date(task: InputTask, clip_id: str, stage: str, key: str) -> bool:
    rec = _prior_clip(task, clip_id).get(stage) or {}
    return rec.get("key") == key and out_path(task, stage, clip_id).is_file()


def process_input(task: InputTask) -> InputResult:
    """Run every stage that is not up to date for one input file; never raises for a bad input or clip
    (a failure outside the stages, e.g. removing stale outputs, fails the input's unfinished clips)."""
    res = InputResult(input_path=task.input_path, input_sha256=task.input_sha256, manifest_key=task.manifest_key)
    try:
        _process(task, res)
    except Exception as exc:
        unfinished = [c for c in res.clips if c.status.get("annotate") not in ("done", "skipped")]
        for c in unfinished:
            c.status = {s: c.status.get(s, "not run") for s in STAGES}
        stage = "retarget" if not res.clips else "annotate"
        res.errors.append(stage_error(task, unfinished[0].clip_id if unfinished else None, stage, exc))
    return res


def _process(task: InputTask, res: InputResult) -> None:
    from wmlabel.robots import get_profile

    try:
        profile = get_profile(task.robot)
    except Exception as exc:
        res.errors.append(stage_error(task, None, "retarget", exc))
        return
    res.retarget_key = retarget_key(task)
    done = _retarget(task, profile, res)
    if done is None:
        return
    clip_ids, status = done
    for clip_id in clip_ids:
        out = ClipOutcome(clip_id=clip_id)
        res.clips.append(out)
        out.status["retarget"] = status
        out.keys["retarget"] = res.retarget_key
        out.outputs["retarget"] = str(out_path(task, "retarget", clip_id))
        _clip_stages(task, profile, clip_id, out, res)


def _retarget(task: InputTask, profile, res: InputResult) -> tuple[list[str], str] | None:
    """Ingest + retarget, unless every clip of this input is up to date: (clip ids, status), None on failure."""
    from wmlabel.ingest.positions import PositionOptions
    from wmlabel.stages.retarget import RetargetStage, read_humans, retarget_humans

    rkey = res.retarget_key
    prior_clips = list(((task.prior or {}).get("clips") or {}).keys())
    if (
        task.prior
        and task.prior.get("sha256") == task.input_sha256
        and prior_clips
        and all(up_to_date(task, c, "retarget", rkey) for c in prior_clips)
    ):
        return prior_clips, "skipped"
    t0, c0 = time.perf_counter(), time.process_time()
    stage_name = "retarget"
    try:
        params = task.stages["retarget"]
        stage = RetargetStage(
            profile,
            make_stage_config("retarget", params, profile),
            fps=params.get("fps"),
            body_model_dir=task.body_model_dir,
            config_path=params.get("config") or None,
            positions=PositionOptions(layout=task.layout),
        )
        stage_name = "ingest"
        humans = read_humans(task.input_path, stage)
        if task.clip_id:
            rename_clips(humans, task.input_path, task.clip_id)
        stage_name = "retarget"
        written = retarget_humans(
            humans, task.input_path, stage_dir(task, "retarget"), stage, provenance=task.provenance
        )
    except Exception as exc:
        res.errors.append(stage_error(task, None, stage_name, exc))
        for c in prior_clips:
            remove_outputs(task, c, "retarget")
        return None
    finally:
        res.stage_time_s["retarget"] += time.perf_counter() - t0
        res.stage_cpu_s["retarget"] += time.process_time() - c0
    clip_ids = [c.clip_id for c in written]
    for c in prior_clips:  # clips the input no longer yields
        if c not in clip_ids:
            remove_outputs(task, c, "retarget")
    return clip_ids, "done"


def rename_clips(humans: list, input_path: str, clip_id: str) -> None:
    """Give the clips of an input the path-derived id: the part of each id the reader took from the file
    name is replaced by ``clip_id`` (a suffix the reader adds for a second clip of the file is kept)."""
    from wmlabel.ingest.common import clip_id_for

    stem = clip_id_for(Path(input_path))
    for h in humans:
        h.clip_id = clip_id + (h.clip_id[len(stem) :] if h.clip_id.startswith(stem) else f"_{h.clip_id}")


def _clip_stages(task: InputTask, profile, clip_id: str, out: ClipOutcome, res: InputResult) -> None:
    """Smooth and annotate one clip (each skipped when up to date)."""
    skey = smooth_key(out.keys["retarget"], clip_id, task)
    spec = scene_spec_for(task, clip_id)
    out.scene = scene_label(spec)
    try:
        scene_id = scene_identity(spec)
    except Exception as exc:  # an unreadable scene file
        res.errors.append(stage_error(task, clip_id, "annotate", exc))
        out.status.update(smooth="not run", annotate="failed")
        return
    akey = annotate_key(skey, scene_id, task)
    out.keys.update(smooth=skey, annotate=akey)
    if not _smooth(task, profile, clip_id, out, res):
        return
    _annotate(task, profile, clip_id, spec, out, res)


def _smooth(task: InputTask, profile, clip_id: str, out: ClipOutcome, res: InputResult) -> bool:
    from wmlabel.stages.smooth import smooth_file

    out.outputs["smooth"] = str(out_path(task, "smooth", clip_id))
    if out.status["retarget"] == "skipped" and up_to_date(task, clip_id, "smooth", out.keys["smooth"]):
        out.status["smooth"] = "skipped"
        return True
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        smooth_file(
            out_path(task, "retarget", clip_id),
            stage_dir(task, "smooth"),
            make_stage_config("smooth", task.stages["smooth"]),
            profile,
        )
        out.status["smooth"] = "done"
        return True
    except Exception as exc:
        res.errors.append(stage_error(task, clip_id, "smooth", exc))
        remove_outputs(task, clip_id, "smooth")
        out.status.update(smooth="failed", annotate="not run")
        return False
    finally:
        res.stage_time_s["smooth"] += time.perf_counter() - t0
        res.stage_cpu_s["smooth"] += time.process_time() - c0


def _annotate(task: InputTask, profile, clip_id: str, spec, out: ClipOutcome, res: InputResult) -> None:
    from wmlabel.stages.annotate import annotate_file

    out.outputs["annotate"] = str(out_path(task, "annotate", clip_id))
    if out.status["smooth"] == "skipped" and up_to_date(task, clip_id, "annotate", out.keys["annotate"]):
        prior = _prior_clip(task, clip_id)
        out.status["annotate"] = "skipped"
        out.frames = int(prior.get("frames", 0))
        out.weightless_fraction = prior.get("weightless_fraction")
        out.interval_s = prior.get("interval_s")
        out.interval_count = int(prior.get("interval_count", 1 if out.interval_s else 0))
        return
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        done = annotate_file(
            out_path(task, "smooth", clip_id),
            stage_dir(task, "annotate"),
            profile,
            make_stage_config("annotate", task.stages["annotate"]),
            spec,
        )
        out.status["annotate"] = "done"
        out.frames = int(len(done.weightless))
        out.weightless_fraction, out.interval_s, out.interval_count = interval_facts(done.weightless, done.fps)
    except Exception as exc:
        res.errors.append(stage_error(task, clip_id, "annotate", exc))
        remove_outputs(task, clip_id, "annotate")
        out.status["annotate"] = "failed"
    finally:
        res.stage_time_s["annotate"] += time.perf_counter() - t0
        res.stage_cpu_s["annotate"] += time.process_time() - c0


def interval_facts(weightless, fps: float) -> tuple[float, list[float] | None, int]:
    """Weightless fraction, [start, end) of the first interval (s), number of intervals."""
    import numpy as np

    w = np.asarray(weightless, dtype=bool)
    frac = float(w.mean()) if len(w) else 0.0
    if not w.any():
        return frac, None, 0
    idx = np.flatnonzero(w)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    end = idx[breaks[0]] if len(breaks) else idx[-1]
    return frac, [float(idx[0] / fps), float((end + 1) / fps)], int(len(breaks) + 1)
