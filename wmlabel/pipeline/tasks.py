"""The pipeline's work unit and what it reports back: plain, picklable values only.

One :class:`InputTask` per input file (it may hold several clips) goes to a worker; an
:class:`InputResult` with one :class:`ClipOutcome` per clip comes back. The big arrays stay in the
worker, which writes each stage's output itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from wmlabel.pipeline.config import STAGES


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
    layout: str | None = None  # joint-position layout preset for files that have no joint names
    clip_id: str | None = None  # the clip id derived from the path where file names collide (else the reader's)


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
    stage_time_s: dict[str, float] = field(default_factory=lambda: {s: 0.0 for s in STAGES})  # worker wall time
    stage_cpu_s: dict[str, float] = field(default_factory=lambda: {s: 0.0 for s in STAGES})  # worker CPU time
    retarget_key: str | None = None
    manifest_key: str | None = None

    @property
    def failed(self) -> bool:
        return bool(self.errors)
