"""The staged pipeline (ingest + retarget → smooth → annotate) behind ``wmlabel run`` and ``wmlabel demo``.

Library API::

    from wmlabel.pipeline import load_pipeline, run_pipeline, print_summary
    cfg = load_pipeline("pipelines/demo.toml", out="/tmp/demo")
    summary = run_pipeline(cfg, executor="local", workers=2)
    print_summary(summary); summary.failed
"""

from wmlabel.pipeline.config import STAGE_DIRS, STAGES, PipelineConfig, SceneRule, load_pipeline, pipelines_dir
from wmlabel.pipeline.runner import InputResult, RunSummary, print_summary, process_input, run_pipeline

__all__ = ["InputResult", "PipelineConfig", "RunSummary", "STAGES", "STAGE_DIRS", "SceneRule", "load_pipeline", "pipelines_dir", "print_summary", "process_input", "run_pipeline"]
