"""The demo tasks: their parameters and checks, the default clip set, :func:`generate`, the demo inputs on disk."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmlabel.demo.clip import SmplClip, write_clip
from wmlabel.demo.design import DEFAULT_FPS
from wmlabel.demo.lean import make_lean
from wmlabel.demo.lie import make_lie
from wmlabel.demo.sit import make_sit


@dataclass(frozen=True)
class Task:
    name: str
    defaults: dict[str, Any]
    make: Callable[..., tuple[SmplClip, Any]]
    clip_name: Callable[[dict], str]

    def check_params(self, params: dict) -> dict:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"task '{self.name}' has no parameter(s) {unknown} (known: {sorted(self.defaults)})")
        p = {**self.defaults, **params}
        for k, v in p.items():
            if isinstance(self.defaults[k], (int, float)) and not isinstance(self.defaults[k], bool):
                if not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"task '{self.name}': {k} must be a number, got {v!r}")
        _RANGES.get(self.name, lambda p: None)(p)
        return p


def _check_sit(p):
    if not 0.15 <= p["seat_height_m"] <= 0.40:
        raise ValueError(f"sit: seat_height_m must be in [0.15, 0.40] m for the G1, got {p['seat_height_m']}")
    if p["duration_s"] < 4.0:
        raise ValueError("sit: duration_s must be at least 4 s")


def _check_lie(p):
    if not 0.0 <= p["incline_deg"] <= 90.0:
        raise ValueError(f"lie: incline_deg must be in [0, 90], got {p['incline_deg']}")
    if p["duration_s"] < 7.0:
        raise ValueError("lie: duration_s must be at least 7 s")


def _check_lean(p):
    if p["contact"] not in ("elbow", "shoulder"):
        raise ValueError(f"lean: contact must be 'elbow' or 'shoulder', got {p['contact']!r}")
    if not 0.0 <= p["raise_m"] <= 0.35:
        raise ValueError(f"lean: raise_m must be in [0, 0.35] m, got {p['raise_m']}")
    if p["duration_s"] < 5.0:
        raise ValueError("lean: duration_s must be at least 5 s")
    if p["wall_distance_m"] is not None and not (
        isinstance(p["wall_distance_m"], (int, float)) and 0.2 <= p["wall_distance_m"] <= 1.0
    ):
        raise ValueError(f"lean: wall_distance_m must be in [0.2, 1.0] m, got {p['wall_distance_m']!r}")


_RANGES = {"sit": _check_sit, "lie": _check_lie, "lean": _check_lean}


TASKS: dict[str, Task] = {
    "sit": Task(
        "sit",
        {"seat_height_m": 0.25, "duration_s": 6.0, "fps": DEFAULT_FPS},
        make_sit,
        lambda p: f"demo_sit_{int(round(p['seat_height_m'] * 100)):03d}cm",
    ),
    "lie": Task(
        "lie",
        {"incline_deg": 45.0, "duration_s": 8.0, "fps": DEFAULT_FPS},
        make_lie,
        lambda p: f"demo_lie_{int(round(p['incline_deg'])):02d}deg",
    ),
    "lean": Task(
        "lean",
        {"raise_m": 0.2, "contact": "elbow", "wall_distance_m": None, "duration_s": 6.5, "fps": DEFAULT_FPS},
        make_lean,
        lambda p: f"demo_lean_{p['contact']}_{int(round(p['raise_m'] * 100)):02d}cm",
    ),
}

#: the demo set of ``pipelines/demo.toml``: one clip per task at the paper's middle condition
DEFAULT_CLIPS: list[dict] = [
    {"task": "sit", "seat_height_m": 0.25},
    {"task": "lie", "incline_deg": 45.0},
    {"task": "lean", "contact": "elbow", "raise_m": 0.2},
]


def generate(task: str, **params) -> tuple[SmplClip, Any]:
    """One demo clip and its robot-frame scene: ``generate("sit", seat_height_m=0.3)``."""
    if task not in TASKS:
        raise ValueError(f"unknown demo task '{task}' (known: {', '.join(TASKS)})")
    p = TASKS[task].check_params(params)
    return TASKS[task].make(**p)


def write_demo_inputs(clips: list, out_dir: str | Path) -> list[tuple[Path, Any]]:
    """Generate the demo clips (``DemoClipSpec`` or dicts with ``task``) into ``out_dir``.

    Returns (npz path, robot-frame Scene, provenance dict) per clip, in order."""
    out_dir = Path(out_dir)
    out = []
    for spec in clips:
        task, params = (
            (spec.task, dict(spec.params))
            if hasattr(spec, "task")
            else (spec["task"], {k: v for k, v in spec.items() if k != "task"})
        )
        clip, scene = generate(task, **params)
        scene.source = {**scene.source, "demo": clip.clip_id}
        out.append((write_clip(clip, out_dir / f"{clip.clip_id}.npz"), scene, clip.provenance))
    return out
