"""Configuration of the G1 tracking environment: plain dataclasses, units in the field names.

Defaults follow the paper (reward table, domain-randomisation table) and, where the paper is
silent, the peers named in ``/work/shared/reference/README.md`` §7 (BeyondMimic/mjlab: 0.005 s x 4,
termination thresholds) and §1 (PBHC: action scale 0.25). See ``docs/env.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class RewardWeights:
    """Weights of the paper's reward table (Table "Reward Terms for Training"), one per named term."""

    keypoint_position: float = 3.0
    root_rotation: float = 0.5
    root_velocity: float = 0.75
    joint_position: float = 32.0  # without feet
    joint_velocity: float = 0.5  # without feet
    termination: float = -200.0
    joint_acceleration: float = -2.5e-8
    joint_velocity_penalty: float = -0.001
    action_rate: float = -0.5
    torque: float = -1e-6
    feet_orientation: float = -62.5
    feet_heading: float = -1e-5


@dataclass
class RewardConfig:
    weights: RewardWeights = field(default_factory=RewardWeights)
    # Coefficients inside the exponentials, as in the table.
    keypoint_sigma: float = 0.1
    root_rotation_sigma: float = 1.0
    root_velocity_sigma: float = 1.0
    joint_position_sigma: float = 1.0
    joint_velocity_sigma: float = 1.0
    # legged_gym / HumanoidVerse (ASAP's code base) multiply every weight by the control period so that
    # returns do not depend on the control rate; the paper's weights are written before that scaling.
    scale_by_dt: bool = True
    # "Relax the tracking constraints on the feet joints": these joints leave the joint terms.
    feet_joint_keywords: tuple[str, ...] = ("ankle",)


@dataclass
class TerminationConfig:
    """Fall detection (BeyondMimic's thresholds, README §7)."""

    root_height_error_m: float = 0.25  # |z_root - z_ref| above this ends the episode
    tilt_error_rad: float = 0.8  # angle between the robot's and the reference's gravity directions
    min_episode_steps: int = 0  # terminations are not checked before this many steps (0 = always)


@dataclass
class RandomizationConfig:
    """The paper's domain-randomisation table, drawn once per episode and per environment."""

    enabled: bool = True
    link_mass_scale: tuple[float, float] = (0.8, 1.2)
    com_offset_m: tuple[float, float] = (-0.1, 0.1)
    com_offset_bodies: tuple[str, ...] = ("torso_link",)  # ASAP randomises the torso's CoM
    friction: tuple[float, float] = (0.5, 1.5)
    motor_strength_scale: tuple[float, float] = (0.8, 1.2)
    kp_scale: tuple[float, float] = (0.75, 1.25)
    kd_scale: tuple[float, float] = (0.75, 1.25)
    action_delay_ms: tuple[float, float] = (5.0, 25.0)


@dataclass
class PushConfig:
    """Random pushes: a horizontal force on the root body, held for a while, seen by the critic."""

    enabled: bool = True
    interval_s: tuple[float, float] = (1.0, 3.0)  # time between the end of one push and the next
    duration_s: tuple[float, float] = (0.1, 0.3)
    force_n: tuple[float, float] = (0.0, 60.0)  # horizontal magnitude
    body: str = "pelvis"


@dataclass
class EnvConfig:
    """Everything the tracking environment needs besides the clip."""

    robot: str = "g1_23dof"
    sim_dt_s: float = 0.005
    decimation: int = 4  # control period = sim_dt_s * decimation = 0.02 s (50 Hz)
    # q_target = q_default + scale_j * a_j with scale_j = action_scale * effort_j / Kp_j when
    # action_scale_by_effort (BeyondMimic's rule for these soft 10 Hz gains: a = 1 asks for a quarter of the
    # motor's effort), else scale_j = action_scale (PBHC's 0.25 rad, meant for stiffer gains).
    action_scale: float = 0.25
    action_scale_by_effort: bool = True
    action_clip: float = 100.0
    # Kp of the profile (README §1: armature · (2π·10 Hz)², ζ = 2) times this; Kd times its square root
    # (same damping ratio). 1 in training; the open-loop replay test stiffens the servos (docs/env.md).
    pd_gain_scale: float = 1.0
    history_steps: int = 4  # n of the paper's o_{t-n:t-1}
    height_grid_m: float = 0.5  # side of the square of terrain samples
    height_ray_max_m: float = 2.0  # a sample with no hit reads this
    reference_state_init: bool = True  # start at a random phase of the clip
    init_noise_joint_rad: float = 0.0
    rewards: RewardConfig = field(default_factory=RewardConfig)
    terminations: TerminationConfig = field(default_factory=TerminationConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    pushes: PushConfig = field(default_factory=PushConfig)
    stepping: str = "auto"  # "rollout" | "threads" | "loop" | "auto" (see vec_env.py)
    num_threads: int = 0  # 0 = all cores

    @property
    def control_dt_s(self) -> float:
        return self.sim_dt_s * self.decimation

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EnvConfig":
        d = dict(d)
        rw = dict(d.pop("rewards", {}))
        weights = RewardWeights(**rw.pop("weights", {}))
        rewards = RewardConfig(weights=weights, **{k: tuple(v) if isinstance(v, list) else v for k, v in rw.items()})
        tup = lambda sub: {k: tuple(v) if isinstance(v, list) else v for k, v in sub.items()}  # noqa: E731
        return cls(
            rewards=rewards,
            terminations=TerminationConfig(**d.pop("terminations", {})),
            randomization=RandomizationConfig(**tup(d.pop("randomization", {}))),
            pushes=PushConfig(**tup(d.pop("pushes", {}))),
            **d,
        )
