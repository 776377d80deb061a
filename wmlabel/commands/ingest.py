from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def main(
    inputs: List[Path] = typer.Argument(..., help="Motion files (AMASS .npz, GVHMR .pt, BVH) or directories (recursive)."),
    out: Path = typer.Option(..., "--out", help="Output dataset directory (human_motion Parquet, one file per clip)."),
    body_model_dir: Optional[Path] = typer.Option(None, "--body-model-dir", help="Folder with SMPL/SMPL-H/SMPL-X model files (else the neutral skeleton)."),
    height_m: Optional[float] = typer.Option(None, "--height-m", help="Subject stature in metres (overrides the estimate)."),
) -> None:
    """Read motion sources into human_motion Parquet (Z-up, metres, SMPL joint names, floor at z = 0)."""
    from wmlabel import dataset as wds
    from wmlabel.cliutil import print_table, progress
    from wmlabel.errors import InputError, WeightlessError
    from wmlabel.ingest import iter_source_files, read_source
    from wmlabel.motion import save_human_motion

    files = [f for f in iter_source_files(inputs) if f.suffix.lower() != ".parquet"]
    if not files:
        raise InputError("no motion files found in the inputs")
    rows, failed = [], 0
    params = {"body_model_dir": None if body_model_dir is None else str(body_model_dir), "height_m": height_m}
    for f in progress(files, total=len(files), description="ingest"):
        try:
            for hm in read_source(f, body_model_dir=body_model_dir, height_m=height_m):
                hm.metadata = wds.derive_metadata(hm.full_metadata(), "human_motion", "ingest", params)
                path = save_human_motion(hm, wds.clip_path(out, hm.clip_id))
                rows.append((hm.clip_id, hm.num_frames, f"{hm.fps:g}", len(hm.joint_names), f"{hm.subject_height_m:.2f}", hm.metadata["source"]["format"], path.name))
        except WeightlessError as exc:
            failed += 1
            typer.echo(f"error: {exc} (skipped)", err=True)
    if rows:
        print_table(f"ingest -> {out}", ["clip", "frames", "fps", "joints", "height m", "format", "file"], rows)
    if failed:
        raise typer.Exit(1)
