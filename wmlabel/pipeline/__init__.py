"""The staged pipeline (ingest + retarget → smooth → annotate) behind ``wmlabel run`` and ``wmlabel demo``.

Library API::

    from wmlabel.pipeline import load_pipeline, run_pipeline, print_summary
    cfg = load_pipeline("pipelines/demo.toml", out="runs/demo")
    summary = run_pipeline(cfg, executor="local", workers=2)
    print_summary(summary); summary.failed

Modules: ``config`` (pipeline files), ``tasks`` (work unit and results), ``keys`` (cache keys, scene
per clip), ``inputs`` (finding and hashing inputs), ``process`` (the stages of one input, run by the
executors), ``manifest`` (the run's records), ``executors`` (process pool, Ray), ``runner`` (the
run), ``summary`` (what it did, printed).
"""

from wmlabel.pipeline.config import STAGE_DIRS, STAGES, PipelineConfig, SceneRule, load_pipeline, pipelines_dir
from wmlabel.pipeline.process import process_input
from wmlabel.pipeline.runner import run_pipeline
from wmlabel.pipeline.summary import RunSummary, print_summary
from wmlabel.pipeline.tasks import InputResult

__all__ = [
    "InputResult",
    "PipelineConfig",
    "RunSummary",
    "STAGES",
    "STAGE_DIRS",
    "SceneRule",
    "load_pipeline",
    "pipelines_dir",
    "print_summary",
    "process_input",
    "run_pipeline",
]
