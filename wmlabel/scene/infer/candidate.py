"""A candidate support (seat, back or wall): its evidence, its confidence score, its box when one was fitted."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from wmlabel.scene.infer.config import InferConfig
from wmlabel.scene.infer.kinematics import Kinematics
from wmlabel.scene.model import Box


def confidence_score(
    need: float, duration_s: float, residual_m: float, core_conflict_frames: int, rest_frames: int, cfg: InferConfig
) -> dict:
    """Confidence in [0, 1]: product of the need for support (fraction of rest frames the body could
    not stand unaided), the duration score, the fit score and the clearance score."""
    dur = min(1.0, duration_s / max(cfg.full_confidence_duration_s, 1e-9))
    fit = 1.0 / (1.0 + (residual_m / max(cfg.residual_scale_m, 1e-9)) ** 2)
    clear = max(0.0, 1.0 - core_conflict_frames / max(0.05 * rest_frames, 1.0))
    return {
        "need": round(need, 4),
        "duration": round(dur, 4),
        "fit": round(fit, 4),
        "clearance": round(clear, 4),
        "confidence": round(need * dur * fit * clear, 4),
    }


@dataclass
class Candidate:
    role: str
    evidence: dict
    box: Box | None = None
    contact_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    reason: str = ""

    @property
    def confidence(self) -> float:
        return float(self.evidence.get("confidence", 0.0))

    def report(self, accepted: bool) -> dict:
        out = {"role": self.role, "accepted": accepted, **self.evidence}
        if self.box is not None:
            out["box"] = asdict(self.box)
        if self.reason:
            out["reason"] = self.reason
        return out


def evidence(role: str, kin: Kinematics, body: str, geoms: list[int], s: int, e: int) -> dict:
    return {
        "role": role,
        "body": body,
        "geoms": [kin.geom_names[g] for g in geoms],
        "start_s": round(s / kin.fps, 4),
        "duration_s": round((e - s) / kin.fps, 4),
    }
