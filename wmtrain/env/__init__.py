"""The G1 tracking environment (stage-1 imitation): MuJoCo physics behind rsl_rl's VecEnv."""

from .config import EnvConfig, PushConfig, RandomizationConfig, RewardConfig, RewardWeights, TerminationConfig
from .reference import Reference, load_reference, reference_from_labels, reference_from_motion

__all__ = [
    "EnvConfig",
    "PushConfig",
    "RandomizationConfig",
    "RewardConfig",
    "RewardWeights",
    "TerminationConfig",
    "Reference",
    "load_reference",
    "reference_from_labels",
    "reference_from_motion",
]
