"""The scene-inference stage on its own: one robot_motion (or labels) file → a scene file and its report.

The scene (robot frame, Z-up, metres) is what ``wmlabel annotate --scene infer`` and a pipeline's
``scene = "infer"`` label the clip on (the same resolution, ``wmlabel.scene.resolve``); the report
``<out dir>/_reports/<clip>.scene_infer.json`` is the one annotate writes, plus ``scene_file``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmlabel.stages.output import write_report, writing


@dataclass
class InferredScene:
    clip_id: str
    scene_file: Path
    scene: Any
    candidates: list[dict]


def infer_scene_file(path: str | Path, target: Path, profile, config=None) -> InferredScene:
    """Infer the scene of one file and write it to ``target`` (``.toml``/``.json``); the report goes
    to ``target.parent/_reports/``."""
    from wmlabel.motion import check_robot, load_robot_motion
    from wmlabel.scene.io import save_scene
    from wmlabel.scene.resolve import INFER, resolve_scene

    motion = load_robot_motion(path)
    check_robot(motion.metadata, profile, path)
    scene, report = resolve_scene(INFER, motion, profile, config, path)
    scene.source = {**scene.source, "input": str(path)}
    out_dir = target.parent
    with writing(out_dir):
        save_scene(scene, target)
    write_report(
        out_dir,
        motion.clip_id,
        "scene_infer",
        {"input": str(path), "scene": scene.to_dict(), "scene_file": str(target), "candidates": report},
    )
    return InferredScene(motion.clip_id, target, scene, report)
