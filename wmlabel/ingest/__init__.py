"""Readers turning motion sources into :class:`~wmlabel.motion.HumanMotion` (Z-up, metres, wxyz,
floor at z = 0, SMPL joint names): AMASS ``.npz`` (SMPL, SMPL-H, SMPL-X), global joint positions
(``.npz`` with ``global_joint_positions``, or a bare ``.npy``), GVHMR ``.pt``, BVH (CMU, LAFAN1), and the
project's own ``human_motion`` Parquet. See ``docs/retarget.md`` for conventions."""

from __future__ import annotations

from pathlib import Path

from wmlabel.errors import InputError, SchemaError

SOURCE_SUFFIXES = (".npz", ".npy", ".pt", ".pth", ".bvh", ".parquet")


def read_source(
    path: str | Path, body_model_dir: str | Path | None = None, height_m: float | None = None, positions=None
) -> list:
    """Read one motion file → list of HumanMotion. Raises InputError naming the file for corrupt or
    unknown input. ``height_m`` overrides the subject's stature (m). ``positions``: a
    :class:`~wmlabel.ingest.positions.PositionOptions` (layout, fps, up axis, units) for joint-position
    files that lack them."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    suffix = path.suffix.lower()
    if suffix == ".npy" or (suffix == ".npz" and _is_positions_npz(path)):
        from wmlabel.ingest.positions import read_positions

        return read_positions(path, positions, height_m=height_m)
    if suffix == ".npz":
        from wmlabel.ingest.amass import read_amass

        return read_amass(path, body_model_dir=body_model_dir, height_m=height_m)
    if suffix in (".pt", ".pth"):
        from wmlabel.ingest.gvhmr import read_gvhmr

        return read_gvhmr(path, body_model_dir=body_model_dir, height_m=height_m)
    if suffix == ".bvh":
        from wmlabel.ingest.bvh import read_bvh

        return read_bvh(path, height_m=height_m)
    if suffix == ".parquet":
        from wmlabel.motion import load_human_motion

        try:
            hm = load_human_motion(path)
        except SchemaError:
            raise
        if height_m is not None:
            hm.subject_height_m = float(height_m)
        return [hm]
    raise InputError(f"unknown motion format '{suffix}' (known: {', '.join(SOURCE_SUFFIXES)})", path)


def _is_positions_npz(path: Path) -> bool:
    from wmlabel.ingest.positions import is_positions_npz

    return is_positions_npz(path)


def iter_source_files(paths) -> list[Path]:
    """Files given, and motion files found recursively in directories given (sorted; ``_``-prefixed
    folders such as ``_reports`` skipped). A path that does not exist is refused before any work, as a typo."""
    out: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise InputError("no such file or directory", p)
        if p.is_dir():
            for f in sorted(p.rglob("*")):
                rel = f.relative_to(p).parts
                if (
                    f.is_file()
                    and f.suffix.lower() in SOURCE_SUFFIXES
                    and not any(part.startswith(("_", ".")) for part in rel)
                ):
                    out.append(f)
        else:
            out.append(p)
    return out
