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
    layout = "smpl22"                  # joint order of joint-position files (.npy, .npz without names)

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

from wmlabel.configio import config_from_dict
from wmlabel.errors import InputError
from wmlabel.ingest import SOURCE_SUFFIXES
from wmlabel.tomlfile import read_toml

#: the stages, in the order they run; each consumes the previous one's output
STAGES: tuple[str, ...] = ("retarget", "smooth", "annotate")
#: input file suffixes the ingest readers understand (for directory inputs): the readers' own list, less the
#: project's Parquet files (a pipeline starts from recordings)
INPUT_SUFFIXES: tuple[str, ...] = tuple(s for s in SOURCE_SUFFIXES if s != ".parquet")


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
    layout: str | None = None  # joint-position layout preset (wmlabel.ingest.layouts)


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


@dataclass
class _FileTables:
    """The top level of a pipeline file (each table checked by its own dataclass below)."""

    name: str | None = None
    robot: str = "g1_23dof"
    output: str | None = None
    inputs: dict = field(default_factory=dict)
    demo: dict | None = None
    stages: dict = field(default_factory=dict)
    scenes: dict = field(default_factory=dict)


@dataclass
class _InputsTable:
    paths: str | list[str] = field(default_factory=list)
    exclude: str | list[str] = field(default_factory=list)
    body_model_dir: str | None = None
    layout: str | None = None


@dataclass
class _DemoTable:
    clips: list = field(default_factory=list)


@dataclass
class _StagesTable:
    retarget: dict = field(default_factory=dict)
    smooth: dict = field(default_factory=dict)
    annotate: dict = field(default_factory=dict)


@dataclass
class _ScenesTable:
    default: str = "flat"
    rules: list = field(default_factory=list)


def _str_list(value: Any, where: str, path: Path) -> list[str]:
    if isinstance(value, str):
        return [value]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise InputError(f"{where} must be a string or a list of strings", path)
    return list(value)


def load_pipeline(path: str | Path, *, out: str | Path | None = None) -> PipelineConfig:
    """Read and check a pipeline TOML. ``out`` overrides the file's ``output``."""
    path = Path(path)
    return pipeline_from_dict(read_toml(path, "pipeline file"), path, out=out)


def pipeline_from_dict(raw: dict, path: str | Path, *, out: str | Path | None = None) -> PipelineConfig:
    """A :class:`PipelineConfig` from the parsed TOML ``raw`` of the file ``path``; every table is checked
    (an unknown key is refused in one line naming ``path`` and the key)."""
    path = Path(path)
    pipeline_dir = path.resolve().parent
    top = config_from_dict(_FileTables, raw, path=path, where="top level")
    output_root = (
        Path(out)
        if out is not None
        else Path(_expand(str(top.output or f"wmlabel-{path.stem}"), Path("."), pipeline_dir))
    )
    inputs = _inputs(config_from_dict(_InputsTable, top.inputs, path=path, where="inputs"), output_root, path)
    demo = _demo_clips(top.demo, path) if top.demo is not None else []
    if not inputs.paths and not demo:
        raise InputError("no inputs: give [inputs] paths or [demo] clips", path)
    stage_tables = config_from_dict(_StagesTable, top.stages, path=path, where="stages")
    stages = {}
    for s in STAGES:
        table = getattr(stage_tables, s)
        if not isinstance(table, dict):
            raise InputError(f"[stages.{s}] must be a table, got {type(table).__name__}", path)
        stages[s] = dict(table)
    for s in STAGES:
        check_stage_params(s, stages[s], path, robot=str(top.robot))
    scenes = config_from_dict(_ScenesTable, top.scenes, path=path, where="scenes")
    _check_scene(str(scenes.default), _expand(str(scenes.default), output_root, pipeline_dir), "scenes.default", path)
    return PipelineConfig(
        name=str(top.name or path.stem),
        robot=str(top.robot),
        output_root=output_root,
        inputs=inputs,
        stages=stages,
        scene_default=_expand(str(scenes.default), output_root, pipeline_dir),
        scene_rules=_scene_rules(scenes.rules, output_root, path),
        demo=demo,
        source_path=path,
    )


def _inputs(table: _InputsTable, output_root: Path, path: Path) -> InputSpec:
    pipeline_dir = path.resolve().parent
    paths = [_expand(p, output_root, pipeline_dir) for p in _str_list(table.paths, "inputs.paths", path)]
    exclude = _str_list(table.exclude, "inputs.exclude", path)
    bmd = table.body_model_dir or None
    layout = table.layout or None
    if layout is not None:
        from wmlabel.ingest.positions import PositionOptions

        try:
            layout = PositionOptions(layout=layout).layout
        except InputError as exc:
            raise InputError(f"[inputs] {exc.problem.replace('--layout', 'layout')}", path) from None
    if bmd and "{out}" not in bmd and not Path(_expand(bmd, output_root, pipeline_dir)).is_dir():
        raise InputError(f"inputs.body_model_dir '{bmd}' is not a folder", path)
    return InputSpec(
        paths=paths,
        exclude=exclude,
        body_model_dir=_expand(bmd, output_root, pipeline_dir) if bmd else None,
        layout=layout,
    )


def _demo_clips(table: dict, path: Path) -> list[DemoClipSpec]:
    from wmlabel.demo import TASKS

    demo = []
    for i, c in enumerate(config_from_dict(_DemoTable, table, path=path, where="demo").clips):
        if not isinstance(c, dict) or c.get("task") not in TASKS:
            raise InputError(f"demo.clips[{i}] needs task = one of {sorted(TASKS)}", path)
        params = {k: v for k, v in c.items() if k != "task"}
        try:
            TASKS[c["task"]].check_params(params)
        except (TypeError, ValueError) as exc:
            raise InputError(f"demo.clips[{i}]: {exc}", path) from None
        demo.append(DemoClipSpec(task=c["task"], params=params))
    return demo


def _scene_rules(rules: list, output_root: Path, path: Path) -> list[SceneRule]:
    pipeline_dir = path.resolve().parent
    out = []
    for i, r in enumerate(rules):
        if not isinstance(r, dict) or not isinstance(r.get("match"), str) or not isinstance(r.get("scene"), str):
            raise InputError(f"scenes.rules[{i}] needs string keys 'match' and 'scene'", path)
        rule = config_from_dict(SceneRule, r, path=path, where=f"scenes.rules[{i}]")
        out.append(SceneRule(match=rule.match, scene=_expand(rule.scene, output_root, pipeline_dir)))
        _check_scene(rule.scene, out[-1].scene, f"scenes.rules[{i}]", path)
    return out


def _check_scene(given: str, spec: str, where: str, path: Path) -> None:
    """Check a preset spec (``chair:seat_height_m=0.25``, ``sofa``) once at load time, so that an unknown preset or a
    bad parameter is refused before any clip runs. A spec that names a file (a path or a file name with a suffix)
    is left to each clip, which records a missing or bad scene file as that clip's failure."""
    from wmlabel.errors import WeightlessError
    from wmlabel.scene.resolve import load_given_scene

    name = given.split(":", 1)[0]
    if "{" in name or "/" in name or "\\" in name or Path(name).suffix:
        return
    try:
        load_given_scene(spec)
    except WeightlessError as exc:
        raise InputError(f"{where} scene '{given}': {exc}", path) from None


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
    from wmlabel.robots import get_profile

    if stage == "retarget" and "fps" in params and not (isinstance(params["fps"], (int, float)) and params["fps"] > 0):
        raise InputError(f"[stages.retarget] fps must be a positive number, got {params['fps']!r}", path)
    try:
        profile = get_profile(robot)
    except InputError as exc:
        raise InputError(exc.problem, exc.path or path) from None
    make_stage_config(stage, params, profile, path=path)


def make_stage_config(stage: str, params: dict, profile=None, *, path: str | Path | None = None):
    """The stage's config object from the pipeline's parameters (pipeline-only keys left out), built by
    :func:`wmlabel.configio.config_from_dict`: an unknown key or a refused value is an :class:`InputError`
    naming ``path`` (the pipeline file) and ``[stages.<stage>]``.

    retarget: the profile's default config (or the ``config`` TOML merged over it), then the
    parameters given; smooth / annotate: their dataclass with the parameters given."""
    where = f"stages.{stage}"
    kwargs = {k: v for k, v in params.items() if k not in PIPELINE_STAGE_KEYS[stage]}
    cls = stage_config_class(stage)
    if stage != "retarget":
        return _build(cls, kwargs, path, where)
    known = {f.name for f in dataclasses.fields(cls)} - _NOT_PARAMS[stage]
    unknown = sorted(set(kwargs) - known)
    if unknown:
        names = ", ".join(sorted(known | PIPELINE_STAGE_KEYS[stage]))
        raise InputError(f"unknown key '{unknown[0]}' in [{where}] (known: {names})", path)
    from wmlabel.retarget import default_config

    try:
        base = default_config(profile, params.get("config") or None)
    except InputError as exc:  # the retarget TOML named by ``config`` is the bad file; the pipeline follows
        raise InputError(f"{exc.problem} ([{where}] config of {path})" if path else exc.problem, exc.path) from None
    current = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    return _build(cls, {**current, **kwargs}, path, where)


def _build(cls, values: dict, path: str | Path | None, where: str):
    """``config_from_dict`` whose every refusal names the table (a config's own checks do not know it)."""
    try:
        return config_from_dict(cls, values, path=path, where=where)
    except InputError as exc:
        if f"[{where}" in exc.problem:
            raise
        raise InputError(f"[{where}]: {exc.problem}", exc.path) from None


def pipelines_dir() -> Path:
    """The shipped pipeline files: the checkout's ``pipelines/`` or the installed ``wmlabel/_pipelines``."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here.parent / "pipelines", here / "_pipelines"):
        if (candidate / "demo.toml").is_file():
            return candidate
    raise InputError("the shipped pipelines (demo.toml) are missing from this installation")
