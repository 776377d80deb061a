"""The paper's evaluation: tracking metrics (E_mpjpe ...), success criteria per task, result tables."""

from wmtrain.evaluate.metrics import TrackingErrors, tracking_errors
from wmtrain.evaluate.rollout import Rollout
from wmtrain.evaluate.success import SuccessCriteria, success

__all__ = ["Rollout", "SuccessCriteria", "TrackingErrors", "success", "tracking_errors"]
