"""The smooth stage: one robot_motion Parquet file → its smoothed robot_motion file and report.

Called by ``wmlabel smooth`` and by the pipeline. The output's metadata is derived from the input's
inside ``wmlabel.smooth.smooth`` (the stage and its parameters appended to ``stage_history``) and
carries the report under ``metadata["smooth"]``, which also names the input file and its content
hash; the report goes to ``<out>/_reports/<clip>.smooth.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wmlabel.errors import InputError
from wmlabel.stages.output import write_report, writing


@dataclass
class SmoothedClip:
    clip_id: str
    path: Path
    report: dict


def check_smooth_input(path: str | Path, cfg) -> str:
    """From the metadata and row count only: refuse what cannot be smoothed; return the clip id."""
    import pyarrow.parquet as pq

    from wmlabel import dataset as wds

    md = wds.read_metadata(path)
    kind = md.get("schema")
    if kind == "labels":
        raise InputError(
            "is a labels file: smoothing comes before annotation; smooth its robot_motion and annotate again", path
        )
    if kind != "robot_motion":
        raise InputError(f"is a '{kind}' file, expected robot_motion", path)
    cfg.check_clip(pq.ParquetFile(path).metadata.num_rows, float(md["fps"]), path)
    return str(md["clip_id"])


def smooth_file(path: str | Path, out_dir: str | Path, cfg, profile=None) -> SmoothedClip:
    """Smooth one file with ``cfg`` (a ``SmoothConfig``). ``profile``: the robot the file must be for
    (default: the one its metadata names)."""
    from wmlabel import dataset as wds
    from wmlabel.motion import RobotMotion, check_robot, save_robot_motion
    from wmlabel.robots import get_profile
    from wmlabel.smooth import smooth

    table, md = wds.read_table(path, "robot_motion")
    profile = profile or get_profile(md["robot"])
    check_robot(md, profile, path)
    smoothed, report = smooth(RobotMotion.from_table(table, md), profile, cfg)
    report["input"] = {"file": str(path), "sha256": wds.file_sha256(path)}
    smoothed.metadata["smooth"] = report
    target = wds.clip_path(out_dir, smoothed.clip_id)
    with writing(out_dir):
        save_robot_motion(smoothed, target)
    write_report(out_dir, smoothed.clip_id, "smooth", report)
    return SmoothedClip(smoothed.clip_id, target, report)
