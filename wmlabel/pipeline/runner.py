"""The staged pipeline: ingest + retarget → smooth → annotate, per input file, resumable and incremental.

Work unit: one input file (it may hold several clips). :func:`process_input` is the stage code that
both executors (process pool, Ray) call; it is a plain function of a picklable :class:`InputTask`
and returns a small picklable :class:`InputResult`; the big arrays stay in the worker, which writes
each stage's output itself (atomic Parquet writes: a file appears whole or not at all).

Incremental runs. Every stage output has a *key*: a hash of everything it depends on.

* retarget: the input file's content hash (sha256), the robot, the retarget parameters and the body
  model folder;
* smooth: the clip's retarget key and the smooth parameters;
* annotate: the clip's smooth key, the annotate parameters and the scene (its spec, and the scene
  file's content hash when it is a file).

The manifest ``<out>/_manifest.jsonl`` records, per input, the keys of the outputs written. A stage
is skipped when its key is unchanged and its output file exists, so changing the smooth window
reruns smooth and annotate but not the retarget, and editing a scene file reruns only annotate.
The parent process alone writes the manifest, one appended line per finished input (the last line
for an input wins; a line cut short by a kill is ignored), compacted at the end of a run.

Failures: a clip that fails at some stage is recorded in ``<out>/_errors.jsonl`` (file, clip, stage,
error), its stale outputs from that stage on are removed, and the run goes on.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import os
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

from wmlabel.errors import InputError, WeightlessError
from wmlabel.pipeline.config import INFER_SCENE, INPUT_SUFFIXES, STAGE_DIRS, STAGES, PipelineConfig, params_hash

MANIFEST_NAME = "_manifest.jsonl"
ERRORS_NAME = "_errors.jsonl"
SUMMARY_NAME = "_summary.json"
#: version of the key recipe; bump to invalidate every manifest entry
KEY_VERSION = 1


# ---------------------------------------------------------------------------- tasks and results


@dataclass
class InputTask:
    """Everything a worker needs for one input file (plain, picklable values only)."""

    input_path: str
    input_sha256: str
    robot: str
    output_root: str
    stages: dict[str, dict[str, Any]]
    body_model_dir: str | None
    scene_rules: list[tuple[str, str]]  # (match glob, scene spec), first match wins
    scene_default: str
    scene_override: dict | None = None  # a scene dict assigned to this input (demo clips)
    prior: dict | None = None  # this input's manifest entry from an earlier run
    provenance: dict | None = None  # merged into the clips' metadata["source"] (demo: synthetic)
    manifest_key: str | None = None  # how the manifest names this input (see manifest_key())


@dataclass
class ClipOutcome:
    clip_id: str
    status: dict[str, str] = field(default_factory=dict)  # stage -> done | skipped | failed | not run
    keys: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    frames: int = 0
    weightless_fraction: float | None = None
    interval_s: list[float] | None = None  # [start, end] of the first weightless interval, seconds
    interval_count: int = 0  # how many separate weightless intervals the clip has
    scene: str | None = None


@dataclass
class InputResult:
    input_path: str
    input_sha256: str
    clips: list[ClipOutcome] = field(default_factory=list)
    errors: list[dict] = field(default_factory=list)  # {file, clip_id, stage, error}
    stage_time_s: dict[str, float] = field(default_factory=lambda: {s: 0.0 for s in STAGES})
    retarget_key: str | None = None
    manifest_key: str | None = None

    @property
    def failed(self) -> bool:
        return bool(self.errors)


# ---------------------------------------------------------------------------- keys


def retarget_key(task: InputTask) -> str:
    return params_hash({"v": KEY_VERSION, "stage": "retarget", "input": task.input_sha256, "robot": task.robot, "params": task.stages["retarget"], "body_model_dir": task.body_model_dir})


def smooth_key(rkey: str, clip_id: str, task: InputTask) -> str:
    return params_hash({"v": KEY_VERSION, "stage": "smooth", "after": rkey, "clip": clip_id, "params": task.stages["smooth"]})


def annotate_key(skey: str, scene_id: str, task: InputTask) -> str:
    return params_hash({"v": KEY_VERSION, "stage": "annotate", "after": skey, "params": task.stages["annotate"], "scene": scene_id})


def scene_spec_for(task: InputTask, clip_id: str) -> str | dict:
    """The scene assigned to a clip: the first matching rule, else the input's own (demo), else the default."""
    from wmlabel.pipeline.config import SceneRule

    for match, spec in task.scene_rules:
        if SceneRule(match, spec).matches(clip_id, task.input_path):
            return spec
    if task.scene_override is not None:
        return task.scene_override
    return task.scene_default


def scene_identity(spec: str | dict) -> str:
    """What annotate's key depends on: the spec, plus the content of a scene file."""
    if isinstance(spec, dict):
        return "dict:" + params_hash(spec)
    p = Path(spec)
    if spec != INFER_SCENE and p.is_file():
        from wmlabel.dataset import file_sha256

        return f"file:{p.resolve()}:{file_sha256(p)}"
    return f"spec:{spec}"


def resolve_scene(spec: str | dict, motion=None, profile=None):
    """A scene spec → :class:`wmlabel.scene.Scene` (and the inference report for ``"infer"``).

    Specs: a scene dict (demo clips), a preset spec (``chair:seat_height_m=0.25``), a scene or mesh
    file, or ``"infer"``: the scene is fitted to where the (smoothed) motion rests
    (:mod:`wmlabel.scene.infer`)."""
    from wmlabel.scene import Scene

    if isinstance(spec, dict):
        return Scene.from_dict(spec), None
    try:
        from wmlabel.scene.infer import resolve_scene as _resolve
    except ImportError:  # scene inference not available in this version
        if spec.strip().lower() == INFER_SCENE:
            raise InputError("scene 'infer' needs wmlabel.scene.infer, which this installation lacks") from None
        from wmlabel.scene.io import load_scene

        return load_scene(spec), None
    return _resolve(spec, motion, profile)


def scene_label(spec: str | dict) -> str:
    if isinstance(spec, dict):
        src = spec.get("source") or {}
        if src.get("preset"):
            params = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted((src.get("params") or {}).items()) if k in _SHOWN_PARAMS)
            return f"{src['preset']}:{params}" if params else src["preset"]
        return spec.get("name", "scene")
    return str(spec)


_SHOWN_PARAMS = {"seat_height_m", "incline_deg", "distance_m", "side"}


# ---------------------------------------------------------------------------- the stage code


def _out_path(task: InputTask, stage: str, clip_id: str) -> Path:
    from wmlabel.dataset import clip_path

    return clip_path(Path(task.output_root) / STAGE_DIRS[stage], clip_id)


def _report_path(task: InputTask, stage: str, clip_id: str) -> Path:
    return _out_path(task, stage, clip_id).parent / "_reports" / f"{_out_path(task, stage, clip_id).stem}.{stage}.json"


def _write_report(task: InputTask, stage: str, clip_id: str, report: dict) -> None:
    from wmlabel.dataset import atomic_write_text

    atomic_write_text(_report_path(task, stage, clip_id), json.dumps(report, indent=2, sort_keys=True, default=_json_default))


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    return str(o)


def _remove_outputs(task: InputTask, clip_id: str, from_stage: str) -> None:
    """Delete a clip's outputs from ``from_stage`` on (they no longer match their inputs)."""
    for s in STAGES[STAGES.index(from_stage):]:
        _out_path(task, s, clip_id).unlink(missing_ok=True)
        _report_path(task, s, clip_id).unlink(missing_ok=True)


def _error(task: InputTask, clip_id: str | None, stage: str, exc: BaseException) -> dict:
    if isinstance(exc, WeightlessError):
        msg = str(exc)
    else:  # an unexpected failure: keep the type and the innermost frame to debug it
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        msg = f"{type(exc).__name__}: {exc}{where}"
    return {"file": task.input_path, "clip_id": clip_id, "stage": stage, "error": msg.splitlines()[0] if msg else type(exc).__name__}


def _prior_clip(task: InputTask, clip_id: str) -> dict:
    return ((task.prior or {}).get("clips") or {}).get(clip_id) or {}


def _up_to_date(task: InputTask, clip_id: str, stage: str, key: str) -> bool:
    rec = _prior_clip(task, clip_id).get(stage) or {}
    return rec.get("key") == key and _out_path(task, stage, clip_id).is_file()


def process_input(task: InputTask) -> InputResult:
    """Run every stage that is not up to date for one input file; never raises for a bad clip."""
    from wmlabel.robots import get_profile

    res = InputResult(input_path=task.input_path, input_sha256=task.input_sha256, manifest_key=task.manifest_key)
    try:
        profile = get_profile(task.robot)
    except Exception as exc:
        res.errors.append(_error(task, None, "retarget", exc))
        return res
    rkey = retarget_key(task)
    res.retarget_key = rkey

    # ---- retarget (with ingest): skipped when every clip of this input is up to date
    prior_clips = list(((task.prior or {}).get("clips") or {}).keys())
    motions: dict[str, Any] = {}  # clip_id -> RobotMotion, loaded lazily when skipped
    if task.prior and task.prior.get("sha256") == task.input_sha256 and prior_clips and all(_up_to_date(task, c, "retarget", rkey) for c in prior_clips):
        clip_ids = prior_clips
        retarget_status = "skipped"
    else:
        retarget_status = "done"
        t0 = time.perf_counter()
        try:
            motions = _ingest_and_retarget(task, profile)
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                raise
            res.errors.append(_error(task, None, "ingest" if isinstance(exc, _IngestFailed) else "retarget", exc.__cause__ if isinstance(exc, _IngestFailed) and exc.__cause__ else exc))
            for c in prior_clips:
                _remove_outputs(task, c, "retarget")
            res.stage_time_s["retarget"] += time.perf_counter() - t0
            return res
        res.stage_time_s["retarget"] += time.perf_counter() - t0
        clip_ids = list(motions)
        for c in prior_clips:  # clips the input no longer yields
            if c not in motions:
                _remove_outputs(task, c, "retarget")

    for clip_id in clip_ids:
        out = ClipOutcome(clip_id=clip_id)
        res.clips.append(out)
        out.status["retarget"] = retarget_status
        out.keys["retarget"] = rkey
        out.outputs["retarget"] = str(_out_path(task, "retarget", clip_id))
        _run_clip_stages(task, profile, clip_id, motions.get(clip_id), out, res)
    return res


class _IngestFailed(Exception):
    pass


def _ingest_and_retarget(task: InputTask, profile) -> dict:
    from wmlabel.ingest import read_source
    from wmlabel.motion import save_robot_motion
    from wmlabel.pipeline.config import make_stage_config
    from wmlabel.retarget import retarget

    try:
        humans = read_source(task.input_path, body_model_dir=task.body_model_dir)
    except Exception as exc:
        raise _IngestFailed(str(exc)) from exc
    if not humans:
        raise _IngestFailed("no clip in the file") from InputError("no clip in the file", task.input_path)
    params = task.stages["retarget"]
    config = make_stage_config("retarget", params, profile)
    out = {}
    for human in humans:
        if task.provenance:
            human.metadata.setdefault("source", {}).update(task.provenance)
        robot, report = retarget(human, profile, config, fps=params.get("fps"))
        robot.metadata.setdefault("pipeline", {})["retarget_key"] = retarget_key(task)
        save_robot_motion(robot, _out_path(task, "retarget", robot.clip_id))
        _write_report(task, "retarget", robot.clip_id, report)
        out[robot.clip_id] = robot
    return out


def _run_clip_stages(task: InputTask, profile, clip_id: str, motion, out: ClipOutcome, res: InputResult) -> None:
    from wmlabel.motion import load_robot_motion, save_labels, save_robot_motion
    from wmlabel.pipeline.config import make_stage_config

    skey = smooth_key(out.keys["retarget"], clip_id, task)
    spec = scene_spec_for(task, clip_id)
    out.scene = scene_label(spec)
    try:
        scene_id = scene_identity(spec)
    except Exception as exc:  # an unreadable scene file
        res.errors.append(_error(task, clip_id, "annotate", exc))
        out.status.update(smooth="not run", annotate="failed")
        return
    akey = annotate_key(skey, scene_id, task)
    out.keys.update(smooth=skey, annotate=akey)

    # ---- smooth
    smoothed = None
    if _up_to_date(task, clip_id, "smooth", skey) and out.status["retarget"] == "skipped":
        out.status["smooth"] = "skipped"
    else:
        t0 = time.perf_counter()
        try:
            from wmlabel.smooth import smooth

            if motion is None:
                motion = load_robot_motion(_out_path(task, "retarget", clip_id))
            smoothed, report = smooth(motion, profile, make_stage_config("smooth", task.stages["smooth"]))
            smoothed.metadata.setdefault("pipeline", {})["smooth_key"] = skey
            save_robot_motion(smoothed, _out_path(task, "smooth", clip_id))
            _write_report(task, "smooth", clip_id, report)
            out.status["smooth"] = "done"
        except Exception as exc:
            res.errors.append(_error(task, clip_id, "smooth", exc))
            _remove_outputs(task, clip_id, "smooth")
            out.status.update(smooth="failed", annotate="not run")
            return
        finally:
            res.stage_time_s["smooth"] += time.perf_counter() - t0
    out.outputs["smooth"] = str(_out_path(task, "smooth", clip_id))

    # ---- annotate
    if out.status["smooth"] == "skipped" and _up_to_date(task, clip_id, "annotate", akey):
        out.status["annotate"] = "skipped"
        prior = _prior_clip(task, clip_id)
        out.frames = int(prior.get("frames", 0))
        out.weightless_fraction = prior.get("weightless_fraction")
        out.interval_s = prior.get("interval_s")
        out.interval_count = int(prior.get("interval_count", 1 if out.interval_s else 0))
    else:
        t0 = time.perf_counter()
        try:
            from wmlabel.annotate import annotate

            if smoothed is None:
                smoothed = load_robot_motion(_out_path(task, "smooth", clip_id))
            scene, infer_report = resolve_scene(spec, smoothed, profile)
            if infer_report is not None:
                _write_report(task, "annotate", clip_id + ".scene", {"scene": scene.to_dict(), "candidates": infer_report})
            labels = annotate(smoothed, profile, scene, make_stage_config("annotate", task.stages["annotate"]))
            labels.metadata.setdefault("pipeline", {})["annotate_key"] = akey
            save_labels(labels, _out_path(task, "annotate", clip_id))
            summary = labels.metadata.get("summary")
            if summary is not None:
                _write_report(task, "annotate", clip_id, summary)
            out.status["annotate"] = "done"
            out.frames = int(labels.num_frames)
            out.weightless_fraction, out.interval_s, out.interval_count = _interval_facts(labels)
        except Exception as exc:
            res.errors.append(_error(task, clip_id, "annotate", exc))
            _remove_outputs(task, clip_id, "annotate")
            out.status["annotate"] = "failed"
        finally:
            res.stage_time_s["annotate"] += time.perf_counter() - t0
    out.outputs["annotate"] = str(_out_path(task, "annotate", clip_id))


def _interval_facts(labels) -> tuple[float, list[float] | None, int]:
    """Weightless fraction, [start, end) of the first interval (s), number of intervals."""
    import numpy as np

    w = np.asarray(labels.weightless_interval, dtype=bool)
    frac = float(w.mean()) if len(w) else 0.0
    if not w.any():
        return frac, None, 0
    idx = np.flatnonzero(w)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    end = idx[breaks[0]] if len(breaks) else idx[-1]
    fps = labels.motion.fps
    return frac, [float(idx[0] / fps), float((end + 1) / fps)], int(len(breaks) + 1)


# ---------------------------------------------------------------------------- inputs and manifest


def find_inputs(config: PipelineConfig) -> list[Path]:
    """The input files: files as given, globs expanded (``**`` recurses), directories searched
    recursively for motion files (``INPUT_SUFFIXES``; ``.``/``_``-prefixed folders and anything under
    the output root skipped, so an output folder inside an input folder is never read back)."""
    import fnmatch

    out_root = Path(config.output_root).resolve()

    def inside_output(f: Path) -> bool:
        try:
            f.resolve().relative_to(out_root)
            return True
        except ValueError:
            return False

    found: list[Path] = []
    for pattern in config.inputs.paths:
        p = Path(pattern)
        if any(ch in pattern for ch in "*?["):
            matches = sorted(Path(m) for m in glob.glob(pattern, recursive=True))
            found += [m for m in matches if m.is_file() and not inside_output(m)]
        elif p.is_dir():
            found += sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in INPUT_SUFFIXES and not any(part.startswith((".", "_")) for part in f.relative_to(p).parts) and not inside_output(f))
        elif p.is_file():
            found.append(p)
        else:
            raise InputError("input path not found (no file, directory or glob match)", p)
    out, seen = [], set()
    for f in found:
        key = f.resolve()
        if key in seen or any(fnmatch.fnmatch(str(f), x) or f.match(x) for x in config.inputs.exclude):
            continue
        seen.add(key)
        out.append(f)
    return out


def manifest_key(input_path: str | Path, root: str | Path) -> str:
    """The manifest's name for an input: relative to the output root when it lies inside it (the demo's
    generated inputs: an output folder moved or copied elsewhere stays up to date), else absolute."""
    p, r = Path(input_path).resolve(), Path(root).resolve()
    try:
        return "./" + p.relative_to(r).as_posix()
    except ValueError:
        return str(p)


def load_manifest(root: Path) -> dict[str, dict]:
    """input path → its latest manifest entry (lines cut short by a kill are ignored)."""
    path = root / MANIFEST_NAME
    entries: dict[str, dict] = {}
    if not path.is_file():
        return entries
    for line in path.read_text().splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(e, dict) and "input" in e:
            if e.get("removed"):
                entries.pop(e["input"], None)
            else:
                entries[e["input"]] = e
    return entries


def _append_line(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fh.write(json.dumps(record, sort_keys=True, default=_json_default) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def manifest_entry(res: InputResult) -> dict:
    clips = {}
    for c in res.clips:
        if c.status.get("annotate") not in ("done", "skipped"):
            continue  # only fully finished clips are remembered
        clips[c.clip_id] = {
            **{s: {"key": c.keys[s], "output": c.outputs[s]} for s in STAGES},
            "frames": c.frames,
            "weightless_fraction": c.weightless_fraction,
            "interval_s": c.interval_s,
            "interval_count": c.interval_count,
        }
    return {"input": res.manifest_key or res.input_path, "file": res.input_path, "sha256": res.input_sha256, "retarget_key": res.retarget_key, "clips": clips, "time_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def _clean_temp_files(root: Path) -> None:
    """Remove temp files a killed worker left behind (atomic writes use hidden ``.<name>.*.tmp``)."""
    for stage in STAGES:
        d = root / STAGE_DIRS[stage]
        if d.is_dir():
            for tmp in list(d.glob(".*.tmp")) + list(d.glob("_reports/.*.tmp")):
                tmp.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- the run


@dataclass
class RunSummary:
    """What a run did: per clip outcomes, per stage counts and times, errors, where things are."""

    output_root: Path
    results: list[InputResult]
    wall_s: float
    executor: str
    workers: int

    @property
    def clips(self) -> list[ClipOutcome]:
        return [c for r in self.results for c in r.clips]

    @property
    def errors(self) -> list[dict]:
        return [e for r in self.results for e in r.errors]

    @property
    def failed(self) -> bool:
        return bool(self.errors)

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
            "stages": {s: {**self.stage_counts()[s], "time_s": self.stage_time_s()[s]} for s in STAGES},
            "frames": self.frames,
            "weightless_fraction": self.weightless_fraction,
            "clips": [dataclasses.asdict(c) for c in self.clips],
            "errors": self.errors,
            "failed": self.failed,
        }


def prepare_tasks(config: PipelineConfig) -> list[InputTask]:
    """Generate demo inputs (if any), find the inputs, hash them and pair them with their manifest entries."""
    from wmlabel.dataset import file_sha256

    root = Path(config.output_root)
    overrides: dict[str, dict] = {}
    provenance: dict[str, dict] = {}
    inputs: list[Path] = []
    if config.demo:
        from wmlabel.demo import write_demo_inputs

        for path, scene, prov in write_demo_inputs(config.demo, root / "inputs"):
            overrides[str(path)] = scene.to_dict()
            provenance[str(path)] = prov
            inputs.append(path)
    if config.inputs.paths:
        inputs += find_inputs(config)
    manifest = load_manifest(root)
    tasks = []
    for p in inputs:
        key = str(p)
        mkey = manifest_key(p, root)
        tasks.append(
            InputTask(
                input_path=key,
                input_sha256=file_sha256(p),
                robot=config.robot,
                output_root=str(root),
                stages=config.stages,
                body_model_dir=config.inputs.body_model_dir,
                scene_rules=[(r.match, r.scene) for r in config.scene_rules],
                scene_default=config.scene_default,
                scene_override=overrides.get(key),
                prior=manifest.get(mkey),
                manifest_key=mkey,
                provenance=provenance.get(key),
            )
        )
    return tasks


def fully_up_to_date(task: InputTask) -> InputResult | None:
    """The result of an input whose every output is current, computed without starting a worker."""
    prior = task.prior
    if not prior or prior.get("sha256") != task.input_sha256 or not prior.get("clips"):
        return None
    rkey = retarget_key(task)
    res = InputResult(input_path=task.input_path, input_sha256=task.input_sha256, retarget_key=rkey, manifest_key=task.manifest_key)
    for clip_id, rec in prior["clips"].items():
        skey = smooth_key(rkey, clip_id, task)
        spec = scene_spec_for(task, clip_id)
        try:
            akey = annotate_key(skey, scene_identity(spec), task)
        except Exception:
            return None
        keys = {"retarget": rkey, "smooth": skey, "annotate": akey}
        if not all(_up_to_date(task, clip_id, s, keys[s]) for s in STAGES):
            return None
        res.clips.append(ClipOutcome(clip_id=clip_id, status={s: "skipped" for s in STAGES}, keys=keys, outputs={s: rec[s]["output"] for s in STAGES}, frames=int(rec.get("frames", 0)), weightless_fraction=rec.get("weightless_fraction"), interval_s=rec.get("interval_s"), interval_count=int(rec.get("interval_count", 1 if rec.get("interval_s") else 0)), scene=scene_label(spec)))
    return res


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
    manifest, ``_errors.jsonl`` (this run's failures) and ``_summary.json``.
    """
    from wmlabel.dataset import atomic_write_text
    from wmlabel.pipeline.executors import get_executor

    t_start = time.perf_counter()
    root = Path(config.output_root)
    root.mkdir(parents=True, exist_ok=True)
    _clean_temp_files(root)
    errors_path = root / ERRORS_NAME
    atomic_write_text(errors_path, "")
    manifest_path = root / MANIFEST_NAME

    tasks = prepare_tasks(config)
    _check_clip_ids_unique(tasks)
    results: list[InputResult] = []

    def record(res: InputResult, from_worker: bool = True) -> None:
        results.append(res)
        for e in res.errors:
            _append_line(errors_path, {**e, "time_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        if from_worker:  # an input that was fully up to date keeps its manifest entry as it is
            entry = manifest_entry(res)
            _append_line(manifest_path, entry if entry["clips"] else {"input": entry["input"], "removed": True})
        if on_result is not None:
            on_result(res)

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
        ex.map(process_input, pending, record, show_progress=show_progress, description=f"{config.name}: {len(pending)} input(s)")
    _compact_manifest(manifest_path)
    order = {t.input_path: i for i, t in enumerate(tasks)}
    results.sort(key=lambda r: order.get(r.input_path, 0))
    summary = RunSummary(output_root=root, results=results, wall_s=time.perf_counter() - t_start, executor=executor, workers=n_workers)
    atomic_write_text(root / SUMMARY_NAME, json.dumps(summary.to_dict(), indent=2, default=_json_default))
    return summary


def _check_clip_ids_unique(tasks: list[InputTask]) -> None:
    seen: dict[str, str] = {}
    for t in tasks:
        stem = Path(t.input_path).stem
        if stem in seen:
            raise InputError(f"two inputs would write the same clip '{stem}' ({seen[stem]} and {t.input_path}); rename one or split the run")
        seen[stem] = t.input_path


def _compact_manifest(path: Path) -> None:
    from wmlabel.dataset import atomic_write_text

    if path.is_file():
        entries = load_manifest(path.parent)
        atomic_write_text(path, "".join(json.dumps(e, sort_keys=True) + "\n" for e in entries.values()))


# ---------------------------------------------------------------------------- printing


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
        iv = "-" if not c.interval_s else f"{c.interval_s[0]:.2f}–{c.interval_s[1]:.2f}" + (f" (+{c.interval_count - 1} more)" if c.interval_count > 1 else "")
        rows.append([c.clip_id, c.scene or "-", c.status.get("retarget", "-"), c.status.get("smooth", "-"), c.status.get("annotate", "-"), c.frames, wf, iv])
    return cols, rows


def print_summary(summary: RunSummary, file=None, max_clip_rows: int = 60) -> None:
    from wmlabel.cliutil import print_table

    if summary.clips and len(summary.clips) <= max_clip_rows:
        print_table("clips", *clip_rows(summary), file=file)
    cols, rows = summary_rows(summary)
    print_table("stages", cols, rows, file=file)
    wf = summary.weightless_fraction
    n_clips = len(summary.clips)
    n_failed = len({(e["file"], e.get("clip_id")) for e in summary.errors})
    n_done = sum(1 for c in summary.clips if c.status.get("annotate") == "done")
    n_skipped = sum(1 for c in summary.clips if all(c.status.get(s) == "skipped" for s in STAGES))
    line = (f"{n_clips} clip(s): {n_done} labelled now, {n_skipped} up to date (skipped), {n_failed} failed; "
            f"{summary.frames} frames, weightless {'-' if wf is None else f'{100 * wf:.1f}%'}; "
            f"{summary.wall_s:.1f} s wall ({summary.executor}, {summary.workers} worker(s)); output: {summary.output_root}")
    print(line, file=file)
    if summary.errors:
        from wmlabel.cliutil import print_table as pt

        pt(f"errors (also in {summary.output_root / ERRORS_NAME})", ["file", "clip", "stage", "error"], [[e["file"], e.get("clip_id") or "-", e["stage"], e["error"]] for e in summary.errors], file=file)
