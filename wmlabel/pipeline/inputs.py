"""The pipeline's inputs: the files a pipeline names, hashed and paired with their manifest entries."""

from __future__ import annotations

import fnmatch
import glob
from pathlib import Path

from wmlabel.errors import InputError
from wmlabel.pipeline.config import INPUT_SUFFIXES, PipelineConfig
from wmlabel.pipeline.manifest import load_manifest, manifest_key
from wmlabel.pipeline.tasks import InputTask


def _inside(f: Path, root: Path) -> bool:
    try:
        f.resolve().relative_to(root)
        return True
    except ValueError:
        return False


def _expand(pattern: str, out_root: Path) -> list[Path]:
    p = Path(pattern)
    if any(ch in pattern for ch in "*?["):
        matches = sorted(Path(m) for m in glob.glob(pattern, recursive=True))
        return [m for m in matches if m.is_file() and not _inside(m, out_root)]
    if p.is_dir():
        return sorted(
            f
            for f in p.rglob("*")
            if f.is_file()
            and f.suffix.lower() in INPUT_SUFFIXES
            and not any(part.startswith((".", "_")) for part in f.relative_to(p).parts)
            and not _inside(f, out_root)
        )
    if p.is_file():
        return [p]
    raise InputError("input path not found (no file, directory or glob match)", p)


def find_inputs(config: PipelineConfig) -> list[Path]:
    """The input files: files as given, globs expanded (``**`` recurses), directories searched
    recursively for motion files (``INPUT_SUFFIXES``; ``.``/``_``-prefixed folders and anything under
    the output root skipped, so an output folder inside an input folder is never read back)."""
    out_root = Path(config.output_root).resolve()
    found = [f for pattern in config.inputs.paths for f in _expand(pattern, out_root)]
    out, seen = [], set()
    for f in found:
        key = f.resolve()
        if key in seen or any(fnmatch.fnmatch(str(f), x) or f.match(x) for x in config.inputs.exclude):
            continue
        seen.add(key)
        out.append(f)
    return out


def prepare_tasks(config: PipelineConfig) -> list[InputTask]:
    """Generate demo inputs (if any), find the inputs, hash them and pair them with their manifest entries.

    Raises InputError when the inputs match no file, or when two inputs would write the same clip."""
    from wmlabel.dataset import file_sha256
    from wmlabel.stages.batch import check_unique_clip_ids, source_clip_ids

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
    if not inputs:
        where = config.source_path or config.name
        raise InputError(
            f"the inputs match no motion file (paths: {', '.join(config.inputs.paths)}; excluded: "
            f"{', '.join(config.inputs.exclude) or 'none'}; files under the output root are never inputs)",
            where,
        )
    check_unique_clip_ids(source_clip_ids(inputs))
    manifest = load_manifest(root)
    tasks = []
    for p in inputs:
        key, mkey = str(p), manifest_key(p, root)
        tasks.append(
            InputTask(
                input_path=key,
                input_sha256=_sha256_or_blank(p, file_sha256),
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
                layout=config.inputs.layout,
            )
        )
    return tasks


def _sha256_or_blank(path: Path, file_sha256) -> str:
    """The content hash; blank for a file that cannot be read (its worker then reports it, the run goes on)."""
    try:
        return file_sha256(path)
    except OSError:
        return ""
