"""Cache keys of the pipeline's stage outputs, and the scene each clip is labelled on.

Every stage output has a *key*: a hash of everything it depends on.

* retarget: the input file's content hash (sha256), the robot, the retarget parameters, the body
  model folder, the joint-position layout (when [inputs] names one) and a path-derived clip id (where file
  names collide);
* smooth: the clip's retarget key and the smooth parameters;
* annotate: the clip's smooth key, the annotate parameters and the scene (its spec, and the scene
  file's content hash when it is a file).

A stage is skipped when its key is unchanged and its output file exists.
"""

from __future__ import annotations

from pathlib import Path

from wmlabel.pipeline.config import SceneRule, params_hash
from wmlabel.pipeline.tasks import InputTask
from wmlabel.scene.resolve import is_infer

#: version of the key recipe; bump to invalidate every manifest entry
KEY_VERSION = 1
#: preset parameters shown in the summary's scene column
_SHOWN_PARAMS = {"seat_height_m", "incline_deg", "distance_m", "side"}


def retarget_key(task: InputTask) -> str:
    return params_hash(
        {
            "v": KEY_VERSION,
            "stage": "retarget",
            "input": task.input_sha256,
            "robot": task.robot,
            "params": task.stages["retarget"],
            "body_model_dir": task.body_model_dir,
            **({"layout": task.layout} if task.layout is not None else {}),  # only when given: old keys stay valid
        }
        # a path-derived clip id renames the outputs: part of the key only where it is used, so the keys of
        # every other input are those of earlier runs
        | ({"clip_id": task.clip_id} if task.clip_id else {})
    )


def smooth_key(rkey: str, clip_id: str, task: InputTask) -> str:
    return params_hash(
        {"v": KEY_VERSION, "stage": "smooth", "after": rkey, "clip": clip_id, "params": task.stages["smooth"]}
    )


def annotate_key(skey: str, scene_id: str, task: InputTask) -> str:
    return params_hash(
        {"v": KEY_VERSION, "stage": "annotate", "after": skey, "params": task.stages["annotate"], "scene": scene_id}
    )


def scene_spec_for(task: InputTask, clip_id: str) -> str | dict:
    """The scene assigned to a clip: the first matching rule, else the input's own (demo), else the default."""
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
    if not is_infer(spec) and p.is_file():
        from wmlabel.dataset import file_sha256

        return f"file:{p.resolve()}:{file_sha256(p)}"
    return f"spec:{spec}"


def scene_label(spec: str | dict) -> str:
    """How the summary names a clip's scene (a preset with its main parameters, or the spec)."""
    if isinstance(spec, dict):
        src = spec.get("source") or {}
        if src.get("preset"):
            params = ",".join(
                f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                for k, v in sorted((src.get("params") or {}).items())
                if k in _SHOWN_PARAMS
            )
            return f"{src['preset']}:{params}" if params else src["preset"]
        return spec.get("name", "scene")
    return str(spec)
