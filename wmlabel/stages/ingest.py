"""The ingest stage on its own: one motion source file → human_motion Parquet per clip.

World frame Z-up, metres, floor at z = 0, SMPL joint names; the metadata records the source file,
its format and content hash, and ``stage_history`` gets the ``ingest`` entry with its parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wmlabel.errors import InputError
from wmlabel.stages.batch import claim_clip
from wmlabel.stages.output import writing


@dataclass
class IngestedClip:
    clip_id: str
    path: Path
    num_frames: int
    fps: float
    num_joints: int
    subject_height_m: float
    format: str


def ingest_params(body_model_dir: str | Path | None, height_m: float | None, positions=None) -> dict:
    """The stage's parameters as recorded; the joint-position options only when some are given."""
    params = {"body_model_dir": None if body_model_dir is None else str(body_model_dir), "height_m": height_m}
    if positions is not None and positions.given():
        params["positions"] = positions.given()
    return params


def ingest_file(
    path: str | Path,
    out_dir: str | Path,
    *,
    body_model_dir=None,
    height_m: float | None = None,
    claimed: dict[str, str] | None = None,
    positions=None,
) -> list[IngestedClip]:
    """Read one source file and write its clips to ``out_dir``. ``claimed`` (clip file name → input,
    shared across a batch) refuses a clip another input already wrote instead of overwriting it.
    ``positions``: :class:`~wmlabel.ingest.positions.PositionOptions` for joint-position files."""
    from wmlabel import dataset as wds
    from wmlabel.ingest import read_source
    from wmlabel.motion import save_human_motion

    params = ingest_params(body_model_dir, height_m, positions)
    humans = read_source(path, body_model_dir=body_model_dir, height_m=height_m, positions=positions)
    if not humans:
        raise InputError("no clip in the file", path)
    done = []
    for hm in humans:
        target = wds.clip_path(out_dir, hm.clip_id)
        claim_clip(claimed, target, hm.clip_id, path)
        hm.metadata = wds.derive_metadata(hm.full_metadata(), "human_motion", "ingest", params)
        with writing(out_dir):
            save_human_motion(hm, target)
        done.append(
            IngestedClip(
                hm.clip_id,
                target,
                hm.num_frames,
                float(hm.fps),
                len(hm.joint_names),
                float(hm.subject_height_m),
                str(hm.metadata["source"].get("format", "-")),
            )
        )
    return done
