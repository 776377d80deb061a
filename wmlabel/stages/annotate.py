"""The annotate stage: one robot_motion (or labels) file + a scene → labels Parquet and its reports.

Called by ``wmlabel annotate`` and by the pipeline. The scene comes from the one scene resolution
(``wmlabel.scene.resolve``): a preset, a scene or mesh file, the scene stored in the input, or
``"infer"`` (fitted to where the clip rests). The labels' metadata is derived inside
``wmlabel.annotate.annotate``. Reports, under ``<out>/_reports/``:

* ``<clip>.annotate.json``: the clip's label summary plus ``file`` (the labels file) and ``input``;
* ``<clip>.scene_infer.json`` for an inferred scene: ``input``, the ``scene`` and every candidate box
  with its evidence, accepted or not (``candidates``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmlabel.stages.output import write_report, writing


@dataclass
class AnnotatedClip:
    clip_id: str
    path: Path
    summary: dict
    scene: Any  # the Scene the clip was labelled on
    inferred: bool
    weightless: Any  # (T,) bool, the weightless interval I
    fps: float


def check_annotate_input(path: str | Path, profile, scene_spec: Any) -> str:
    """From the metadata only: refuse a file annotate cannot label; return its clip id."""
    from wmlabel import dataset as wds
    from wmlabel.errors import InputError
    from wmlabel.motion import check_robot

    md = wds.read_metadata(path)
    if md.get("schema") not in ("robot_motion", "labels"):
        raise InputError(f"is a '{md.get('schema')}' file, annotate needs robot_motion", path)
    check_robot(md, profile, path)
    if scene_spec is None and not md.get("scene"):
        raise InputError("has no scene in its metadata: pass --scene", path)
    return str(md["clip_id"])


def annotate_file(
    path: str | Path,
    out_dir: str | Path,
    profile,
    cfg,
    scene_spec: Any = None,
    *,
    given_scene=None,
    infer_config=None,
    replays: dict | None = None,
) -> AnnotatedClip:
    """Label one file. ``scene_spec``: see ``wmlabel.scene.resolve``; ``given_scene``: that spec's
    scene loaded once for a batch (see ``resolve.load_given_scene``); ``replays``: a cache of contact
    replays per scene, shared by the files of a batch (the same labels, built once)."""
    from wmlabel.annotate import annotate
    from wmlabel.dataset import clip_path
    from wmlabel.motion import check_robot, load_robot_motion, save_labels
    from wmlabel.scene.resolve import resolve_scene

    motion = load_robot_motion(path)
    check_robot(motion.metadata, profile, path)
    if given_scene is not None:
        scene, infer_report = given_scene, None
    else:
        scene, infer_report = resolve_scene(scene_spec, motion, profile, infer_config, path)
    if infer_report is not None:
        write_report(
            out_dir,
            motion.clip_id,
            "scene_infer",
            {"input": str(path), "scene": scene.to_dict(), "candidates": infer_report},
        )
    labels = annotate(motion, profile, scene, cfg, replay=_replay(replays, scene, profile, cfg))
    target = clip_path(out_dir, motion.clip_id)
    with writing(out_dir):
        save_labels(labels, target)
    summary = labels.metadata["summary"]
    write_report(out_dir, motion.clip_id, "annotate", {**summary, "file": str(target), "input": str(path)})
    return AnnotatedClip(
        motion.clip_id, target, summary, scene, infer_report is not None, labels.weightless_interval, float(motion.fps)
    )


def _replay(replays: dict | None, scene, profile, cfg):
    """The batch's contact replay for a robot-frame scene (None: annotate builds its own)."""
    if replays is None or scene.frame != "robot":
        return None
    from wmlabel.annotate.contacts import ContactReplay

    key = id(scene)
    if key not in replays:
        replays[key] = ContactReplay(profile, scene, cfg.replay_distance_m)
    return replays[key]
