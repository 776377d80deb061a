"""Configuration of the G1 tracking environment: validated dataclasses, units in the field names.

Defaults follow the paper (reward table, domain-randomisation table) and, where the paper is silent,
the peers named in ``docs/env.md``: ASAP/PBHC for the gains and the 0.25 rad action
scale (§1), BeyondMimic/mjlab for 0.005 s x 4, termination thresholds and adaptive start sampling (§7).
The curricula (assistive force, push/randomisation strength, termination thresholds) are training aids
that change with training progress p ∈ [0, 1] and are off in evaluation. See ``docs/env.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field

from wmlabel.errors import InputError

GAIN_SETS = ("asap", "beyondmimic")
# Learning aids (EnvConfig.with_training_aids): whether the assistive wrench is one of them, and the share of
# episodes that start at the clip's first frame (measurements behind both: docs/results.md).
AIDS_ASSIST = False
AIDS_FIRST_FRAME_RATIO = 0.5
CONES = ("pyramidal", "elliptic")
TERMINATION_MODES = ("tracking", "robot")


def _check_finite(values, where: str) -> None:
    """Every number of a config (nested tables and lists included) is finite: an inf or NaN option is refused."""
    items = values.items() if isinstance(values, dict) else enumerate(values)
    for key, v in items:
        name = f"{where}.{key}" if where else str(key)
        if isinstance(v, (dict, list, tuple)):
            _check_finite(v, name)
        elif isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"env config: {name} must be a finite number, got {v}")


def _check_range(name: str, lo_hi, lo_ok: float | None = None) -> None:
    lo, hi = lo_hi
    if lo > hi or (lo_ok is not None and lo < lo_ok):
        raise InputError(
            f"env config: {name} must be an ordered range (low ≤ high"
            f"{'' if lo_ok is None else f', low ≥ {lo_ok}'}), got {lo_hi}"
        )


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
    """When an episode ends.

    ``mode="tracking"`` (training): BeyondMimic's thresholds on the error against the reference (README §7),
    loosened linearly from the ``*_start`` values at progress 0 to the final values at ``loosen_end_progress``.
    ``mode="robot"`` (evaluation, as the paper judges falls): the robot fell when a body other than the feet
    touches the ground or the pelvis is below ``fall_pelvis_height_m``; tracking errors are only metrics."""

    mode: str = "tracking"
    root_height_error_m: float = 0.25  # |z_root - z_ref| above this ends the episode
    tilt_error_rad: float = 0.8  # angle between the robot's and the reference's gravity directions
    root_height_error_start_m: float | None = None  # None: no loosening
    tilt_error_start_rad: float | None = None
    loosen_end_progress: float = 0.5
    min_episode_steps: int = 0  # terminations are not checked before this many steps (0 = always)
    fall_pelvis_height_m: float = 0.2  # mode "robot": pelvis origin below this (world z) is a fall

    def __post_init__(self):
        if self.mode not in TERMINATION_MODES:
            raise InputError(
                f"env config: terminations.mode must be one of {', '.join(TERMINATION_MODES)}, got '{self.mode}'"
            )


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

    def __post_init__(self):
        for name in (
            "link_mass_scale",
            "com_offset_m",
            "friction",
            "motor_strength_scale",
            "kp_scale",
            "kd_scale",
            "action_delay_ms",
        ):
            _check_range(f"randomization.{name}", getattr(self, name))


@dataclass
class PushConfig:
    """Random pushes: a horizontal force on the root body, held for a while, seen by the critic."""

    enabled: bool = True
    interval_s: tuple[float, float] = (1.0, 3.0)  # time between the end of one push and the next
    duration_s: tuple[float, float] = (0.1, 0.3)
    force_n: tuple[float, float] = (0.0, 60.0)  # horizontal magnitude
    body: str = "pelvis"

    def __post_init__(self):
        for name in ("interval_s", "duration_s", "force_n"):
            _check_range(f"pushes.{name}", getattr(self, name), 0.0)


@dataclass
class AssistConfig:
    """Assistive wrench on the root (Yu, Turk & Liu 2018): a PD pull toward the reference root pose,
    F = s·(kp·(p̂ − p) − kd·v), τ = s·(kp_rot·rotvec(q̂ q⁻¹) − kd_rot·ω),
    world frame. ``fade`` picks the schedule of the scale s: ``"time"`` holds s = 1 up to ``hold_progress`` then
    falls linearly to 0 at ``fade_end_progress``; ``"performance"`` starts at s = 1 and, every ``window_episodes``
    finished training episodes, lowers s by ``fade_step`` when at least ``success_up`` of them succeeded (lasted
    ``success_steps`` control steps, or reached their clip's end when ``time_out_success``) and raises it by
    ``rise_step`` when fewer than ``success_down`` did (Yu, Turk & Liu lower the assistance when a success
    threshold is met). Never in evaluation."""

    enabled: bool = False
    kp_n_m: float = 2000.0
    kd_n_s_m: float = 100.0
    kp_rot_nm_rad: float = 300.0
    kd_rot_nm_s_rad: float = 20.0
    max_force_n: float = 400.0
    max_torque_nm: float = 150.0
    hold_progress: float = 0.1
    fade_end_progress: float = 0.5
    fade: str = "time"
    success_steps: int = 150
    time_out_success: bool = True
    window_episodes: int = 64
    success_up: float = 0.8
    success_down: float = 0.5
    fade_step: float = 0.1
    rise_step: float = 0.05

    def __post_init__(self):
        if not 0.0 <= self.hold_progress <= self.fade_end_progress:
            raise InputError("env config: assist needs 0 ≤ hold_progress ≤ fade_end_progress")
        if self.fade not in ("time", "performance"):
            raise InputError(f"env config: assist.fade must be 'time' or 'performance', not {self.fade!r}")
        if not 0.0 <= self.success_down <= self.success_up <= 1.0:
            raise InputError("env config: assist needs 0 ≤ success_down ≤ success_up ≤ 1")
        steps_ok = 0 < self.fade_step <= 1 and 0 <= self.rise_step <= 1
        if self.success_steps < 1 or self.window_episodes < 1 or not steps_ok:
            raise InputError("env config: assist needs success_steps, window_episodes ≥ 1, 0 < fade_step ≤ 1, "
                             "0 ≤ rise_step ≤ 1")


@dataclass
class CurriculumConfig:
    """Training progress p = min(1, control steps per environment / ``steps``); ``steps`` 0 means p = 1
    (no curriculum: evaluation, play, and runs that do not ask for one). Pushes and randomisation ranges
    stay at ``*_start_scale`` of their width until ``ramp_start_progress``, then grow linearly to the full width at
    ``ramp_end_progress``."""

    steps: int = 0
    push_start_scale: float = 1.0
    randomization_start_scale: float = 1.0
    ramp_start_progress: float = 0.0
    ramp_end_progress: float = 0.5

    def __post_init__(self):
        if self.steps < 0 or not 0.0 <= self.ramp_start_progress < self.ramp_end_progress <= 1.0:
            raise InputError(
                "env config: curriculum needs steps ≥ 0 and 0 ≤ ramp_start_progress < ramp_end_progress ≤ 1"
            )


@dataclass
class StartSamplingConfig:
    """Where episodes start. ``mode``: "uniform" (reference state initialisation at a uniform phase),
    "adaptive" (BeyondMimic: phase bins weighted toward where episodes fail), "start" (the first frame)."""

    mode: str = "adaptive"
    # Share of episodes that start at the clip's first frame whatever the mode (where evaluation starts). The
    # rest follow ``mode``. A fall in the first seconds then ends most episodes, so the early phase is trained
    # until the robot gets through it and reaches the later phases on its own.
    first_frame_ratio: float = 0.0
    bin_s: float = 0.2  # phase-bin width
    uniform_ratio: float = 0.1  # share of the probability mass spread uniformly over the bins
    kernel_decay: float = 0.8  # a failure in bin b also raises bins b−1, b−2, … by decay^k
    kernel_size: int = 3
    ema_alpha: float = 0.05  # weight of the newest failure counts in the running count

    def __post_init__(self):
        if self.mode not in ("uniform", "adaptive", "start"):
            raise InputError(f"env config: start.mode must be uniform, adaptive or start, got '{self.mode}'")
        if not 0.0 <= self.first_frame_ratio <= 1.0:
            raise InputError(f"env config: start.first_frame_ratio must be in [0, 1], got {self.first_frame_ratio}")


@dataclass
class PhysicsConfig:
    """MuJoCo solver settings (``mjOption``) and the feet's collision geometry. ``foot_geoms``: "box" (default:
    one box per foot whose sole is the rectangle bounding the MJCF's capsule contact points, at their height; up
    to 4 contacts per foot instead of 14, 1.76× the env steps/s) or "capsules" (the MJCF's 7 sole capsules per
    foot); ``foot_box_contacts`` False drops the feet's contacts with scene boxes (they still touch the ground).
    ``bench/env.py`` compares speed, trajectories (against the trajectories' own sensitivity to a 1e-4 rad nudge of
    the start) and closed-loop standing of these settings against MuJoCo's defaults with capsules (docs/env.md)."""

    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-8
    cone: str = "pyramidal"
    foot_geoms: str = "box"
    foot_box_contacts: bool = True

    def __post_init__(self):
        if self.cone not in CONES:
            raise InputError(f"env config: physics.cone must be one of {', '.join(CONES)}, got '{self.cone}'")
        if self.foot_geoms not in ("capsules", "box"):
            raise InputError(f"env config: physics.foot_geoms must be capsules or box, got '{self.foot_geoms}'")


@dataclass
class EnvConfig:
    """Everything the tracking environment needs besides the clip."""

    robot: str = "g1_23dof"
    sim_dt_s: float = 0.005
    decimation: int = 4  # control period = sim_dt_s * decimation = 0.02 s (50 Hz)
    # Gain set (wmtrain/env/gains.py): "asap" = ASAP/PBHC's stiff gains with a flat 0.25 rad action scale,
    # "beyondmimic" = the profile's 10 Hz gains with BeyondMimic's scale 0.25 · effort / Kp.
    gains: str = "asap"
    action_scale: float = 0.25
    action_scale_by_effort: bool | None = None  # None: the gain set's rule
    action_clip: float = 100.0
    # Residual actions (a deviation from the paper, off by default): q* = q̂_t + scale·a (the reference's
    # pose at the current phase) instead of q* = q_default + scale·a.
    residual_actions: bool = False
    # Ankle balance feedback (a deviation, off by default): both ankle-pitch targets get
    # + ankle_tilt_feedback · (g_x − ĝ_x), rad per unit of the gravity direction's forward component in the
    # pelvis frame (robot minus reference, ≈ the forward tilt error in rad), on top of the policy's action.
    # The standing G1 is an inverted pendulum that its 40 N m/rad ankles cannot hold; this two-line law is the
    # ankle strategy the policy would otherwise have to discover first (docs/env.md "Ankle feedback").
    ankle_tilt_feedback: float = 0.0
    # Kp of the gain set times this; Kd times its square root (same damping ratio).
    pd_gain_scale: float = 1.0
    history_steps: int = 4  # n of the paper's o_{t-n:t-1}
    height_grid_m: float = 0.5  # side of the square of terrain samples
    height_ray_max_m: float = 2.0  # a sample with no hit reads this
    reference_state_init: bool = True  # False: every episode starts at the clip's first frame
    # The critic also reads the episode's randomised parameters (a deviation: the paper's critic has root velocity,
    # friction and push force only). Actor and deployment are unchanged; see observations.domain_terms.
    privileged_domain: bool = False
    init_noise_joint_rad: float = 0.0
    rewards: RewardConfig = field(default_factory=RewardConfig)
    terminations: TerminationConfig = field(default_factory=TerminationConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    pushes: PushConfig = field(default_factory=PushConfig)
    assist: AssistConfig = field(default_factory=AssistConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    start: StartSamplingConfig = field(default_factory=StartSamplingConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    stepping: str = "auto"  # "rollout" | "threads" | "loop" | "auto" (see backend.py)
    num_threads: int = 0  # 0 = all cores

    def __post_init__(self):
        if self.gains not in GAIN_SETS:
            raise InputError(f"env config: gains must be one of {', '.join(GAIN_SETS)}, got '{self.gains}'")
        if self.sim_dt_s <= 0 or self.decimation < 1 or self.action_scale <= 0:
            raise InputError("env config: sim_dt_s, decimation and action_scale must be positive")
        _check_finite(asdict(self), "")

    @property
    def control_dt_s(self) -> float:
        return self.sim_dt_s * self.decimation

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> EnvConfig:
        """Inverse of :meth:`to_dict` (lists become tuples); an unknown key is an error."""
        return _from_dict(cls, d, "env")

    def with_training_aids(self, curriculum_steps: int, assist: bool = AIDS_ASSIST) -> EnvConfig:
        """This configuration with the single-machine learning aids of docs/env.md on: pushes and randomisation
        growing from a quarter of their width, termination thresholds loosening from tight ones, adaptive start
        sampling with half of the episodes from the clip's first frame, and (``assist``) root assistance fading to
        zero by mid-training; ``curriculum_steps`` control steps per environment make progress run from 0 to 1
        (the run's length)."""
        return dataclasses.replace(
            self,
            assist=dataclasses.replace(self.assist, enabled=bool(assist)),
            curriculum=dataclasses.replace(
                self.curriculum, steps=int(curriculum_steps), push_start_scale=0.25, randomization_start_scale=0.25
            ),
            terminations=dataclasses.replace(
                self.terminations, root_height_error_start_m=0.15, tilt_error_start_rad=0.5
            ),
            start=dataclasses.replace(self.start, mode="adaptive", first_frame_ratio=AIDS_FIRST_FRAME_RATIO),
        )

    def after_curriculum(self) -> EnvConfig:
        """The training configuration where the curricula end (progress 1: no assistance, full pushes and
        randomisation, final thresholds): what a later stage (WM fine-tuning) continues with."""
        return dataclasses.replace(
            self, assist=dataclasses.replace(self.assist, enabled=False), curriculum=CurriculumConfig()
        )

    def evaluation(self) -> EnvConfig:
        """This configuration as evaluation runs it (:func:`evaluation_overrides`)."""
        return EnvConfig.from_dict(merge_overrides(self.to_dict(), evaluation_overrides()))


def evaluation_overrides() -> dict:
    """How evaluation, play and the training run's own evaluation change a run's configuration: episodes from the
    clip's first frame, falls judged by the robot (not by tracking error), no assistance, no curriculum (so
    randomisation and pushes at full strength when enabled)."""
    return {
        "reference_state_init": False,
        "init_noise_joint_rad": 0.0,
        "terminations": {"mode": "robot"},
        "assist": {"enabled": False},
        "curriculum": {"steps": 0},
        "start": {"mode": "start"},
    }


def merge_overrides(d: dict, overrides: dict) -> dict:
    """``d`` with ``overrides`` applied, nested dicts merged one level deep."""
    out = dict(d)
    for k, v in overrides.items():
        out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) else v
    return out


def _from_dict(cls, d: dict, where: str):
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(d) - set(known)
    if unknown:
        raise InputError(f"{where} config: unknown setting(s) {', '.join(sorted(unknown))}")
    kw = {}
    for k, v in d.items():
        sub = _NESTED.get((cls, k))
        if sub is not None:
            kw[k] = _from_dict(sub, dict(v), f"{where}.{k}")
        else:
            kw[k] = tuple(v) if isinstance(v, list) else v
    return cls(**kw)


_NESTED = {
    (EnvConfig, "rewards"): RewardConfig,
    (RewardConfig, "weights"): RewardWeights,
    (EnvConfig, "terminations"): TerminationConfig,
    (EnvConfig, "randomization"): RandomizationConfig,
    (EnvConfig, "pushes"): PushConfig,
    (EnvConfig, "assist"): AssistConfig,
    (EnvConfig, "curriculum"): CurriculumConfig,
    (EnvConfig, "start"): StartSamplingConfig,
    (EnvConfig, "physics"): PhysicsConfig,
}
