"""The ingest + retarget stage: one motion source file → robot_motion Parquet per clip, with its report.

Called by ``wmlabel retarget`` and by the pipeline (``wmlabel run``), so both write the same file:
the robot motion (root pose in the world frame, Z-up, metres, wxyz; joints in the profile's order)
with metadata derived from the source's (``dataset.derive_metadata``: provenance kept, the stage and
its parameters appended to ``stage_history``), and ``<out>/_reports/<clip>.retarget.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmlabel.errors import InputError
from wmlabel.stages.batch import check_rate, claim_clip
from wmlabel.stages.output import write_report, writing

#: retarget config fields that are not parameters (the body map is recorded in metadata["retarget"])
_NOT_PARAMS = ("bodies", "path")


@dataclass
class RetargetStage:
    """What the stage runs with: the robot profile, the effective retarget config, the output rate
    (None: the source's), the body-model folder (None: the neutral skeleton), the subject's stature
    override in metres, the retarget TOML merged over the profile's (for the record), and what
    joint-position files may lack (:class:`~wmlabel.ingest.positions.PositionOptions`; a file without a
    rate is read at ``fps``, which then is also its output rate)."""

    profile: Any
    config: Any  # wmlabel.retarget.RetargetConfig
    fps: float | None = None
    body_model_dir: str | None = None
    height_m: float | None = None
    config_path: str | None = None
    positions: Any = None  # wmlabel.ingest.positions.PositionOptions

    def __post_init__(self) -> None:
        if self.fps is not None:
            check_rate(self.fps, "--fps")
        if self.config.method not in ("dls", "mink"):
            raise InputError(f"--method must be dls or mink, not '{self.config.method}'")
        if self.height_m is not None and not (isinstance(self.height_m, (int, float)) and 0 < self.height_m < 10):
            raise InputError(f"--height-m must be a stature in metres (0 to 10), got {self.height_m}")
        if self.body_model_dir is not None and not Path(self.body_model_dir).is_dir():
            raise InputError("body model folder not found (--body-model-dir / body_model_dir)", self.body_model_dir)
        self.body_model_dir = None if self.body_model_dir is None else str(self.body_model_dir)
        self.config_path = None if self.config_path is None else str(self.config_path)

    def params(self) -> dict:
        """The parameters recorded in the output's metadata: the effective config, not how it was given."""
        cfg = {k: v for k, v in self.config.to_dict().items() if k not in _NOT_PARAMS}
        extra = {"positions": self.positions.given()} if self.positions is not None and self.positions.given() else {}
        return {
            "robot": self.profile.name,
            "fps": None if self.fps is None else float(self.fps),
            "config": self.config_path,
            "body_model_dir": self.body_model_dir,
            "height_m": self.height_m,
            **extra,
            **cfg,
        }


@dataclass
class RetargetedClip:
    clip_id: str
    path: Path
    report: dict
    num_frames: int
    fps: float


def read_humans(path: str | Path, stage: RetargetStage) -> list:
    """The ingest half: the source file's clips as HumanMotion (Z-up, metres). Raises InputError."""
    from dataclasses import replace

    from wmlabel.ingest import read_source
    from wmlabel.ingest.positions import PositionOptions

    opts = stage.positions if stage.positions is not None else PositionOptions()
    if opts.fps is None and stage.fps is not None:  # a file without a rate is read at the output rate
        opts = replace(opts, fps=float(stage.fps), fps_is_output_rate=True)
    humans = read_source(path, body_model_dir=stage.body_model_dir, height_m=stage.height_m, positions=opts)
    if not humans:
        raise InputError("no clip in the file", path)
    return humans


def retarget_humans(
    humans: list,
    source: str | Path,
    out_dir: str | Path,
    stage: RetargetStage,
    *,
    provenance: dict | None = None,
    claimed: dict[str, str] | None = None,
) -> list[RetargetedClip]:
    """The retarget half: each clip onto the robot, written to ``out_dir`` with its report.

    ``provenance`` is merged into the clips' ``metadata["source"]`` (the demo: synthetic). ``claimed``
    (clip file name → the input that wrote it, shared across a batch) refuses a clip another input
    of the batch already wrote, instead of overwriting it."""
    from wmlabel import dataset as wds
    from wmlabel.motion import save_robot_motion
    from wmlabel.retarget import retarget

    profile, params = stage.profile, stage.params()
    done = []
    for human in humans:
        target = wds.clip_path(out_dir, human.clip_id)
        claim_clip(claimed, target, human.clip_id, source)
        if provenance:
            human.metadata.setdefault("source", {}).update(provenance)
        motion, report = retarget(human, profile, stage.config, fps=stage.fps)
        motion.metadata = wds.derive_metadata(
            human.full_metadata(),
            "robot_motion",
            "retarget",
            params,
            robot=profile.name,
            joint_names=list(profile.joint_names),
            fps=float(motion.fps),
            retarget=motion.metadata["retarget"],
        )
        with writing(out_dir):
            save_robot_motion(motion, target)
        report["output"] = str(target)
        write_report(out_dir, motion.clip_id, "retarget", report)
        done.append(RetargetedClip(motion.clip_id, target, report, motion.num_frames, float(motion.fps)))
    return done


def retarget_file(path: str | Path, out_dir: str | Path, stage: RetargetStage, **kwargs) -> list[RetargetedClip]:
    """Ingest and retarget one source file (see :func:`retarget_humans` for ``kwargs``)."""
    return retarget_humans(read_humans(path, stage), path, out_dir, stage, **kwargs)
