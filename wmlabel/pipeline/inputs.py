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


def _glob_root(pattern: str) -> Path:
    """The folder a glob searches: its leading components without a wildcard."""
    parts = Path(pattern).parts
    k = next((i for i, part in enumerate(parts) if any(ch in part for ch in "*?[")), len(parts))
    return Path(*parts[:k]) if k else Path(".")


def _expand(pattern: str, out_root: Path) -> list[tuple[Path, Path]]:
    """(file, input root) of every file a pattern names; the root is the folder given, a glob's folder
    before its first wildcard, or a file's own folder."""
    p = Path(pattern)
    if any(ch in pattern for ch in "*?["):
        matches = sorted(Path(m) for m in glob.glob(pattern, recursive=True))
        root = _glob_root(pattern)
        return [(m, root) for m in matches if m.is_file() and not _inside(m, out_root)]
    if p.is_dir():
        return sorted(
            (f, p)
            for f in p.rglob("*")
            if f.is_file()
            and f.suffix.lower() in INPUT_SUFFIXES
            and not any(part.startswith((".", "_")) for part in f.relative_to(p).parts)
            and not _inside(f, out_root)
        )
    if p.is_file():
        return [(p, p.parent)]
    raise InputError("input path not found (no file, directory or glob match)", p)


def find_inputs(config: PipelineConfig) -> list[Path]:
    """The input files: files as given, globs expanded (``**`` recurses), directories searched
    recursively for motion files (``INPUT_SUFFIXES``; ``.``/``_``-prefixed folders and anything under
    the output root skipped, so an output folder inside an input folder is never read back)."""
    return [f for f, _ in find_inputs_with_roots(config)]


def find_inputs_with_roots(config: PipelineConfig) -> list[tuple[Path, Path]]:
    """:func:`find_inputs` with the input root each file was found under."""
    out_root = Path(config.output_root).resolve()
    found = [pair for pattern in config.inputs.paths for pair in _expand(pattern, out_root)]
    out, seen = [], set()
    for f, root in found:
        key = f.resolve()
        if key in seen or any(fnmatch.fnmatch(str(f), x) or f.match(x) for x in config.inputs.exclude):
            continue
        seen.add(key)
        out.append((f, root))
    return out


def split_non_motion(pairs: list[tuple[Path, Path]]) -> tuple[list[tuple[Path, Path]], list[dict]]:
    """Motion files, and the files skipped as holding no motion (``{"file", "reason"}``: an AMASS subject's
    ``shape.npz``, a ``*_stagei.npz``), which a dataset tree carries beside its clips."""
    from wmlabel.ingest.amass import non_motion_reason

    keep, skipped = [], []
    for f, root in pairs:
        reason = non_motion_reason(f)
        if reason is None:
            keep.append((f, root))
        else:
            skipped.append({"file": str(f), "reason": reason})
    return keep, skipped


def derived_clip_ids(pairs: list[tuple[Path, Path]]) -> dict[Path, str]:
    """Clip ids for files whose name-derived ids collide (AMASS trial names recur across subject folders):
    the path below the input root, folders joined by ``_`` (``subj01/walk_poses.npz`` → ``subj01_walk_poses``).

    Files whose id is unique keep it. The ids depend only on the set of inputs, so a re-run over the same
    tree names every clip as before."""
    from wmlabel.dataset import clip_path
    from wmlabel.ingest.common import clip_id_for

    groups: dict[str, list[tuple[Path, Path]]] = {}
    for f, root in pairs:
        if f.suffix.lower() != ".parquet":  # a Parquet input's id is in its metadata
            groups.setdefault(clip_path(".", clip_id_for(f)).name, []).append((f, root))
    out = {}
    for members in groups.values():
        if len(members) < 2:
            continue
        for f, root in members:
            try:
                rel = f.resolve().relative_to(root.resolve())
            except ValueError:
                rel = Path(f.name)
            out[f] = clip_id_for(Path("_".join(rel.parent.parts + (rel.name,))))
    return out


def prepare_tasks(config: PipelineConfig, skipped: list | None = None) -> list[InputTask]:
    """Generate demo inputs (if any), find the inputs, hash them and pair them with their manifest entries.

    Files with no motion (:func:`split_non_motion`) are left out and appended to ``skipped``; clip ids that
    would collide are derived from the path (:func:`derived_clip_ids`). Raises InputError when the inputs
    match no motion file, or when two inputs would still write the same clip."""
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
    ids: dict[Path, str] = {}
    if config.inputs.paths:
        found, non_motion = split_non_motion(find_inputs_with_roots(config))
        if skipped is not None:
            skipped += non_motion
        inputs += [f for f, _ in found]
        ids = derived_clip_ids(found)
    if not inputs:
        where = config.source_path or config.name
        raise InputError(
            f"the inputs match no motion file (paths: {', '.join(config.inputs.paths)}; excluded: "
            f"{', '.join(config.inputs.exclude) or 'none'}; files under the output root are never inputs)",
            where,
        )
    check_unique_clip_ids([(f, ids.get(f, cid)) for f, cid in source_clip_ids(inputs)])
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
                clip_id=ids.get(p),
            )
        )
    return tasks


def _sha256_or_blank(path: Path, file_sha256) -> str:
    """The content hash; blank for a file that cannot be read (its worker then reports it, the run goes on)."""
    try:
        return file_sha256(path)
    except OSError:
        return ""
