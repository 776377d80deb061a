"""Pipeline descriptions: ``pipelines/*.toml`` → :class:`PipelineConfig`.

A pipeline file says what to run (inputs), how (the stages and their parameters), on which scene each
clip is labelled, for which robot, and where the results go. Layout (every key but ``inputs`` optional)::

    name = "demo"
    robot = "g1_23dof"
    output = "wmlabel-demo"            # output root (CLI --out overrides)

    [inputs]
    paths = ["data/amass/**/*.npz"]    # files, globs (** recurses) and directories (searched recursively)
    exclude = ["**/*_stagei.npz"]      # globs left out
    body_model_dir = ""                # SMPL/SMPL-H/SMPL-X model folder; "" = neutral skeleton

    [demo]                             # optional: generate the built-in demo motions as inputs
    clips = [{ task = "sit", seat_height_m = 0.25 }, ...]

    [stages.retarget]                  # fields of wmlabel.retarget.RetargetConfig, plus fps
    fps = 50
    [stages.smooth]                    # fields of wmlabel.smooth.SmoothConfig
    [stages.annotate]                  # fields of wmlabel.annotate.AnnotateConfig

    [scenes]
    default = "flat"
    [[scenes.rules]]                   # first matching rule wins
    match = "sit_*"                    # glob on the clip id or the input file's name
    scene = "chair:seat_height_m=0.25" # preset spec, scene file (TOML/JSON/mesh) or "infer" (wmlabel.scene.resolve)

Paths: relative paths are resolved against the current directory; ``{out}`` expands to the output
root and ``{pipeline_dir}`` to the directory holding the TOML file. Stage parameters are checked
against the stage's config dataclass when the file is loaded, so a typo fails before any work.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wmlabel.errors import InputError
from wmlabel.tomlfile import read_toml

#: the stages, in the order they run; each consumes the previous one's output
STAGES: tuple[str, ...] = ("retarget", "smooth", "annotate")
#: input file suffixes the ingest readers understand (for directory inputs)
INPUT_SUFFIXES: tuple[str, ...] = (".npz", ".pt", ".pth", ".bvh", ".pkl")


@dataclass
class SceneRule:
    """Scene for the clips whose id or input file name matches ``match`` (a glob, or an exact id)."""

    match: str
    scene: str

    def matches(self, clip_id: str, input_path: str | Path | None) -> bool:
        names = [clip_id]
        if input_path is not None:
            p = Path(input_path)
            names += [p.name, p.stem, str(p)]
        return any(fnmatch.fnmatchcase(n, self.match) for n in names)


@dataclass
class InputSpec:
    paths: list[str] = field(default_factory=list)
    exclude: list[str] = field(default_factory=list)
    body_model_dir: str | None = None


@dataclass
class DemoClipSpec:
    """One generated demo clip: ``task`` (sit | lie | lean) and that task's parameters."""

    task: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class PipelineConfig:
    """A parsed pipeline file. ``stages[name]`` holds that stage's parameters (plain values)."""

    name: str = "pipeline"
    robot: str = "g1_23dof"
    output_root: Path = Path("wmlabel-out")
    inputs: InputSpec = field(default_factory=InputSpec)
    stages: dict[str, dict[str, Any]] = field(default_factory=lambda: {s: {} for s in STAGES})
    scene_default: str = "flat"
    scene_rules: list[SceneRule] = field(default_factory=list)
    demo: list[DemoClipSpec] = field(default_factory=list)
    source_path: Path | None = None

    def scene_for(self, clip_id: str, input_path: str | Path | None = None) -> str:
        """The scene spec for a clip: the first matching rule, else the default."""
        for rule in self.scene_rules:
            if rule.matches(clip_id, input_path):
                return rule.scene
        return self.scene_default


#: dataset directory of each stage's output, under the output root
STAGE_DIRS = {"retarget": "retarget", "smooth": "smooth", "annotate": "labels"}


def params_hash(obj: Any) -> str:
    """A stable short hash of plain JSON-able parameters (key order does not matter)."""
    text = json.dumps(obj, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------- loading


def _expand(text: str, out: Path, pipeline_dir: Path) -> str:
    return text.replace("{out}", str(out)).replace("{pipeline_dir}", str(pipeline_dir))


def _check_keys(table: dict, allowed: set[str], where: str, path: Path) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InputError(f"[{where}] has unknown key(s) {unknown} (known: {sorted(allowed)})", path)


def _str_list(value: Any, where: str, path: Path) -> list[str]:
    if isinstance(value, str):
        return [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"{where} must be a string or a list of strings", path)
    return list(value)


def load_pipeline(path: str | Path, *, out: str | Path | None = None) -> PipelineConfig:
    """Read and check a pipeline TOML. ``out`` overrides the file's ``output``."""
    path = Path(path)
    return pipeline_from_dict(read_toml(path, "pipeline file"), path, out=out)


def pipeline_from_dict(raw: dict, path: str | Path, *, out: str | Path | None = None) -> PipelineConfig:
    path = Path(path)
    pipeline_dir = path.resolve().parent
    _check_keys(raw, {"name", "robot", "output", "inputs", "demo", "stages", "scenes"}, "top level", path)
    output_root = (
        Path(out)
        if out is not None
        else Path(_expand(str(raw.get("output", f"wmlabel-{path.stem}")), Path("."), pipeline_dir))
    )

    inp = raw.get("inputs", {})
    if not isinstance(inp, dict):
        raise InputError("[inputs] must be a table", path)
    _check_keys(inp, {"paths", "exclude", "body_model_dir"}, "inputs", path)
    paths = [_expand(p, output_root, pipeline_dir) for p in _str_list(inp.get("paths", []), "inputs.paths", path)]
    exclude = _str_list(inp.get("exclude", []), "inputs.exclude", path)
    bmd = inp.get("body_model_dir") or None
    inputs = InputSpec(
        paths=paths, exclude=exclude, body_model_dir=_expand(bmd, output_root, pipeline_dir) if bmd else None
    )

    demo: list[DemoClipSpec] = []
    if "demo" in raw:
        d = raw["demo"]
        if not isinstance(d, dict):
            raise InputError("[demo] must be a table", path)
        _check_keys(d, {"clips"}, "demo", path)
        from wmlabel.demo import TASKS

        for i, c in enumerate(d.get("clips", [])):
            if not isinstance(c, dict) or c.get("task") not in TASKS:
                raise InputError(f"demo.clips[{i}] needs task = one of {sorted(TASKS)}", path)
            params = {k: v for k, v in c.items() if k != "task"}
            try:
                TASKS[c["task"]].check_params(params)
            except (TypeError, ValueError) as exc:
                raise InputError(f"demo.clips[{i}]: {exc}", path) from None
            demo.append(DemoClipSpec(task=c["task"], params=params))
    if not inputs.paths and not demo:
        raise InputError("no inputs: give [inputs] paths or [demo] clips", path)

    stages_raw = raw.get("stages", {})
    if not isinstance(stages_raw, dict):
        raise InputError("[stages] must be a table", path)
    _check_keys(stages_raw, set(STAGES), "stages", path)
    stages = {s: dict(stages_raw.get(s, {}) or {}) for s in STAGES}
    for s in STAGES:
        check_stage_params(s, stages[s], path, robot=str(raw.get("robot", "g1_23dof")))

    scenes = raw.get("scenes", {})
    if not isinstance(scenes, dict):
        raise InputError("[scenes] must be a table", path)
    _check_keys(scenes, {"default", "rules"}, "scenes", path)
    rules = []
    for i, r in enumerate(scenes.get("rules", [])):
        if not isinstance(r, dict) or not isinstance(r.get("match"), str) or not isinstance(r.get("scene"), str):
            raise InputError(f"scenes.rules[{i}] needs string keys 'match' and 'scene'", path)
        _check_keys(r, {"match", "scene"}, f"scenes.rules[{i}]", path)
        rules.append(SceneRule(match=r["match"], scene=_expand(r["scene"], output_root, pipeline_dir)))
    default = _expand(str(scenes.get("default", "flat")), output_root, pipeline_dir)

    return PipelineConfig(
        name=str(raw.get("name", path.stem)),
        robot=str(raw.get("robot", "g1_23dof")),
        output_root=output_root,
        inputs=inputs,
        stages=stages,
        scene_default=default,
        scene_rules=rules,
        demo=demo,
        source_path=path,
    )


# ---------------------------------------------------------------------------- stage parameters

#: keys the pipeline itself reads from a stage's table (not fields of the stage's config dataclass)
PIPELINE_STAGE_KEYS = {"retarget": {"fps", "config"}, "smooth": set(), "annotate": set()}
#: config fields that are not parameters (filled by the stage's own loader)
_NOT_PARAMS = {"retarget": {"bodies", "path"}, "smooth": set(), "annotate": set()}


def stage_config_class(stage: str):
    """The config dataclass of a stage (imported lazily: the stage modules are heavy)."""
    if stage == "retarget":
        from wmlabel.retarget import RetargetConfig

        return RetargetConfig
    if stage == "smooth":
        from wmlabel.smooth import SmoothConfig

        return SmoothConfig
    if stage == "annotate":
        from wmlabel.annotate import AnnotateConfig

        return AnnotateConfig
    raise KeyError(stage)


def check_stage_params(stage: str, params: dict, path: str | Path | None = None, robot: str = "g1_23dof") -> None:
    """Refuse parameters the stage does not know, and values its config rejects, before any work."""
    extra = PIPELINE_STAGE_KEYS[stage]
    cls = stage_config_class(stage)
    names = {f.name for f in dataclasses.fields(cls)} - _NOT_PARAMS[stage]
    unknown = sorted(set(params) - names - extra)
    if unknown:
        raise InputError(f"[stages.{stage}] has unknown parameter(s) {unknown} (known: {sorted(names | extra)})", path)
    if stage == "retarget" and "fps" in params and not (isinstance(params["fps"], (int, float)) and params["fps"] > 0):
        raise InputError(f"[stages.retarget] fps must be a positive number, got {params['fps']!r}", path)
    try:
        from wmlabel.robots import get_profile

        make_stage_config(stage, params, get_profile(robot))
    except InputError as exc:
        raise InputError(f"[stages.{stage}]: {exc}", path) from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"[stages.{stage}]: {exc}", path) from None


def make_stage_config(stage: str, params: dict, profile=None):
    """The stage's config object from the pipeline's parameters (pipeline-only keys left out).

    retarget: the profile's default config (or the ``config`` TOML merged over it), then the
    parameters given; smooth / annotate: their dataclass with the parameters given."""
    kwargs = {k: v for k, v in params.items() if k not in PIPELINE_STAGE_KEYS[stage]}
    if stage == "retarget":
        from wmlabel.retarget import default_config

        base = default_config(profile, params.get("config") or None)
        return dataclasses.replace(base, **kwargs) if kwargs else base
    return stage_config_class(stage)(**kwargs)


def pipelines_dir() -> Path:
    """The shipped pipeline files: the checkout's ``pipelines/`` or the installed ``wmlabel/_pipelines``."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here.parent / "pipelines", here / "_pipelines"):
        if (candidate / "demo.toml").is_file():
            return candidate
    raise InputError("the shipped pipelines (demo.toml) are missing from this installation")
