"""Robot keypoint targets from a human clip: bone-wise scaling, frames built from positions, stance.

All outputs are in the world frame (Z-up, m), per frame, ready for the IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter, uniform_filter1d

from wmlabel import rotations as rot
from wmlabel.geometry import hysteresis, min_duration, runs_of_true
from wmlabel.ingest.skeleton import (
    NEUTRAL_ANKLE_HEIGHT_M,
    NEUTRAL_STATURE_M,
    NEUTRAL_TOE_HEIGHT_M,
    SMPL_JOINT_NAMES,
    SMPL_PARENTS,
)
from wmlabel.motion import finite_difference
from wmlabel.rotations import frame_from_left_up

#: ankle_roll_link origin height above the sole bottom when the G1 foot is flat (sole capsules at
#: z = −0.025 in the foot frame, radius 0.01)
ROBOT_ANKLE_ABOVE_SOLE_M = 0.035
#: heading-free foot pitch of the human foot at rest: atan2(ankle − toe height, rest ankle→toe length)
_REST_FOOT_LENGTH_OVER_HEIGHT = 0.122 / NEUTRAL_STATURE_M


@dataclass
class Targets:
    pos: np.ndarray  # (T, B, 3) target positions per config body
    rot: np.ndarray  # (T, B, 3, 3) target orientations (identity where none)
    stance: np.ndarray  # (T, 2) bool, left / right foot in stance
    scales: dict  # every factor used, for the metadata
    contact_weight: np.ndarray | None = None  # (T, 2) in [0, 1]: stance ramped over ``stance_blend_s``
    root_speed_max_m_s: np.ndarray | None = None  # (T, 3) bound on the robot root's speed per axis (m/s)


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _odd_frames(seconds: float, fps: float) -> int:
    """An odd window length (frames, ≥ 1) covering ``seconds`` at ``fps``."""
    n = int(round(seconds * fps))
    return max(1, n + 1 - n % 2)


def scale_positions(human, config, P: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """Bone-wise scaled human joint positions (T, J, 3), world frame: root by (root_xy, root_z)·g, every
    other joint = its parent's target + bone_scale · g · (human bone), g = reference height / subject
    height. ``P``: the positions to scale (default: the clip's)."""
    g = config.reference_height_m / float(human.subject_height_m)
    P = human.joint_pos_m if P is None else P
    out = np.empty_like(P)
    names, parents = list(human.joint_names), list(human.joint_parents)
    root = names.index("pelvis") if "pelvis" in names else parents.index(-1)
    out[:, root] = P[:, root] * np.array([config.root_xy * g, config.root_xy * g, config.root_z * g])
    order = sorted(range(len(names)), key=lambda j: _depth(parents, j))
    bones = {}
    for j in order:
        p = parents[j]
        if j == root or p < 0:
            if j != root:
                out[:, j] = out[:, root] + (P[:, j] - P[:, root]) * config.default_bone * g
            continue
        s = config.bone_scale(names[j]) * g
        bones[names[j]] = s
        out[:, j] = out[:, p] + s * (P[:, j] - P[:, p])
    return out, {
        "global_g": g,
        "root_xy": config.root_xy * g,
        "root_z": config.root_z * g,
        "bones": bones,
        "reference_height_m": config.reference_height_m,
        "subject_height_m": float(human.subject_height_m),
    }


def _depth(parents, j):
    d = 0
    while parents[j] >= 0:
        j = parents[j]
        d += 1
    return d


def filtered_keypoints(human, config) -> np.ndarray:
    """(T, J, 3) joint positions (world, m) with the ankle track and the toe-relative-to-ankle track
    median-filtered over ``keypoint_median_s`` (a glitch of a foot keypoint shorter than half the
    window is removed, a real motion passes nearly unchanged), then every track low-passed by a
    Gaussian of ``position_sigma_s`` (sensor noise above ~1 / (2π σ) Hz; human motion lives below it)."""
    from scipy.ndimage import gaussian_filter1d

    P = np.array(human.joint_pos_m, dtype=np.float64)
    n = _odd_frames(config.keypoint_median_s, human.fps)
    names = list(human.joint_names)
    if n >= 3 and len(P) >= n:
        for side in ("left", "right"):
            a = names.index(f"{side}_ankle")
            foot = P[:, names.index(f"{side}_foot")] - P[:, a] if f"{side}_foot" in names else None
            P[:, a] = median_filter(P[:, a], size=(n, 1), mode="nearest")
            if foot is not None:  # the toe relative to the ankle: a foot vector that turns slowly
                P[:, names.index(f"{side}_foot")] = P[:, a] + median_filter(foot, size=(n, 1), mode="nearest")
    sigma = config.position_sigma_s * human.fps
    if sigma > 0 and len(P) > 2:
        P = gaussian_filter1d(P, sigma, axis=0, mode="nearest")
    return P


def human_sole_heights(human, P: np.ndarray | None = None) -> np.ndarray:
    """(T, 2) estimated sole height (m, above the floor) of the left / right human foot, from the
    positions ``P`` (default: the clip's): min of ankle − ankle height and toe − toe height."""
    ing = human.metadata.get("ingest", {}) if isinstance(human.metadata, dict) else {}
    s = human.subject_height_m / NEUTRAL_STATURE_M
    ah = float(ing.get("ankle_height_m", NEUTRAL_ANKLE_HEIGHT_M * s))
    th = float(ing.get("toe_height_m", NEUTRAL_TOE_HEIGHT_M * s))
    P = human.joint_pos_m if P is None else P
    names = human.joint_names
    out = []
    for side in ("left", "right"):
        z = P[:, names.index(f"{side}_ankle"), 2] - ah
        if f"{side}_foot" in names:
            z = np.minimum(z, P[:, names.index(f"{side}_foot"), 2] - th)
        out.append(z)
    return np.stack(out, axis=1)


def stance_mask(human, config, P: np.ndarray | None = None) -> np.ndarray:
    """(T, 2) bool contact state per foot. A foot lands when its sole is within ``stance_height_m`` of
    the floor and its ankle moves slower than ``stance_speed_m_s``; it lifts off only when the sole
    rises above ``stance_release_height_m`` or the ankle moves faster than ``stance_release_speed_m_s``
    (hysteresis); states shorter than ``stance_min_duration_s`` are removed."""
    P = human.joint_pos_m if P is None else P
    names = human.joint_names
    sole = human_sole_heights(human, P)
    n_min = max(1, int(round(config.stance_min_duration_s * human.fps)))
    out = []
    for k, side in enumerate(("left", "right")):
        speed = np.linalg.norm(finite_difference(P[:, names.index(f"{side}_ankle")], human.fps), axis=-1)
        on = (speed < config.stance_speed_m_s) & (sole[:, k] < config.stance_height_m)
        off = (speed > config.stance_release_speed_m_s) | (sole[:, k] > config.stance_release_height_m)
        out.append(min_duration(hysteresis(on, off), n_min))
    return np.stack(out, axis=1)


def stance_weight(stance: np.ndarray, fps: float, blend_s: float) -> np.ndarray:
    """(T, 2) contact weight in [0, 1]: the stance mask averaged over ``blend_s`` (centred), so the
    targets that depend on contact ramp over that time instead of switching in one frame."""
    n = _odd_frames(blend_s, fps)
    w = np.asarray(stance, dtype=np.float64)
    return w if n < 3 else uniform_filter1d(w, n, axis=0, mode="nearest")


def lock_stance_xy(xy: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """(T, 2) foot target with every contiguous stance run held at the run's mean position, and the
    swing frames between runs shifted linearly so the track stays continuous (no skate in stance)."""
    out = np.array(xy, dtype=np.float64)
    runs = runs_of_true(stance)
    if not runs:
        return out
    T = len(out)
    offs = np.zeros((T, 2))
    anchors = []  # (frame, offset) at run ends, to blend the swing frames in between
    for a, b in runs:
        mean = xy[a:b].mean(axis=0)
        offs[a:b] = mean - xy[a:b]
        anchors += [(a, mean - xy[a]), (b - 1, mean - xy[b - 1])]
    frames = np.array([f for f, _ in anchors], dtype=float)
    vals = np.array([o for _, o in anchors])
    ts = np.flatnonzero(~np.asarray(stance, dtype=bool))
    for c in range(2):
        offs[ts, c] = np.interp(ts, frames, vals[:, c])
    return out + offs


def blend_to(R_from: np.ndarray, R_to: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(T, 3, 3) geodesic blend: ``R_from`` turned toward ``R_to`` by the fraction ``w`` (T,)."""
    rel = rot.quat_to_rotvec(rot.quat_from_matrix(np.swapaxes(R_from, -1, -2) @ R_to))
    return R_from @ rot.matrix_from_rotvec(rel * np.asarray(w)[:, None])


def trunk_frames(P: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """World (T, 3, 3) pelvis and torso target frames from keypoint positions: pelvis from the hips
    (left) and the pelvis → spine1 direction (up); torso from the shoulders and spine3 → neck."""

    def j(n):
        return P[:, names.index(n)]

    mid_sh = (j("left_shoulder") + j("right_shoulder")) / 2
    pel_up = (j("spine1") if "spine1" in names else mid_sh) - j("pelvis")
    top = "neck" if "neck" in names else ("head" if "head" in names else None)
    base = "spine3" if "spine3" in names else "pelvis"
    up = (j(top) - j(base)) if top else mid_sh - j("pelvis")
    return {
        "pelvis": frame_from_left_up(j("left_hip") - j("right_hip"), pel_up),
        "torso": frame_from_left_up(j("left_shoulder") - j("right_shoulder"), up),
    }


def swing_foot_frame(P: np.ndarray, names: list[str], side: str, pelvis: np.ndarray, rest_pitch: float) -> np.ndarray:
    """World (T, 3, 3) frame of a human foot from three keypoints: forward along ankle → toe (less the
    rest pitch), left from the knee–ankle–toe plane blended with the pelvis' left axis (the plane's
    normal fades out as shin and foot align, where it is undefined); yaw stays defined when the foot
    points down (a kick, a kneel)."""
    a = P[:, names.index(f"{side}_ankle")]
    d = _unit(P[:, names.index(f"{side}_foot")] - a)
    left = pelvis[:, :, 1]
    if f"{side}_knee" in names:
        shin = _unit(P[:, names.index(f"{side}_knee")] - a)
        left = left + np.cross(shin, d)  # |shin × d| = sin(angle): weight 0 when aligned
    y = _unit(left - d * np.sum(left * d, axis=-1, keepdims=True))
    R = np.stack([d, y, np.cross(d, y)], axis=-1)
    return R @ rot.matrix_about("y", np.full(len(P), -rest_pitch))


def shin_foot_frame(P: np.ndarray, names: list[str], side: str, pelvis: np.ndarray) -> np.ndarray:
    """World (T, 3, 3) frame of a human foot whose toe is not tracked (a 15-body layout): the foot at a
    neutral ankle, up along the shin (ankle → knee), left from the hip–knee–ankle plane blended with the
    pelvis' left axis (the plane's normal fades out as the leg straightens); the pelvis' heading when the
    clip has no knee. It turns with the leg, so the foot target never fights the knee."""
    if f"{side}_knee" not in names:
        return rot.matrix_about("z", np.arctan2(pelvis[:, 1, 0], pelvis[:, 0, 0]))
    a, k = P[:, names.index(f"{side}_ankle")], P[:, names.index(f"{side}_knee")]
    left = pelvis[:, :, 1]
    if f"{side}_hip" in names:
        left = left + np.cross(_unit(k - P[:, names.index(f"{side}_hip")]), _unit(a - k))  # |.| = sin(knee bend)
    return frame_from_left_up(left, k - a)


def heading_frame(R_swing: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """(T, 3, 3) flat foot frame (heading only) from a swing frame's forward axis; where that axis
    points steeply up or down, the pelvis' heading takes over smoothly."""
    fx = R_swing[:, :2, 0]
    horiz = np.linalg.norm(fx, axis=-1, keepdims=True)
    h = fx + np.maximum(0.0, 0.5 - horiz) * pelvis[:, :2, 0]
    return rot.matrix_about("z", np.arctan2(h[:, 1], h[:, 0]))


def foot_targets(human, config, P, pelvis, stance, sole_local, g) -> tuple[dict, dict]:
    """Per side: the ankle target height (T,) and the foot frame (T, 3, 3). The foot frame is the
    human's in the air and flat (heading only) in contact, blended by the contact weight; it is then
    low-passed on SO(3) and rate-limited (``foot_turn_rate_max_rad_s``), so it cannot jump. The ankle
    height follows the human's scaled sole height (never below the floor) in the air, the robot's
    ankle height above a flat sole in contact, and is raised until the tilted sole clears the floor."""
    names = list(human.joint_names)
    ing = human.metadata.get("ingest", {}) if isinstance(human.metadata, dict) else {}
    s = human.subject_height_m / NEUTRAL_STATURE_M
    ah = float(ing.get("ankle_height_m", NEUTRAL_ANKLE_HEIGHT_M * s))
    th = float(ing.get("toe_height_m", NEUTRAL_TOE_HEIGHT_M * s))
    rest_pitch = np.arctan2(ah - th, _REST_FOOT_LENGTH_OVER_HEIGHT * human.subject_height_m)
    sole = human_sole_heights(human, P)
    w = stance_weight(stance, human.fps, config.stance_blend_s)
    sigma = config.orientation_sigma_s * human.fps
    frames, heights = {}, {}
    for k, side in enumerate(("left", "right")):
        if f"{side}_foot" in names:
            R_swing = swing_foot_frame(P, names, side, pelvis, rest_pitch)
        else:
            R_swing = shin_foot_frame(P, names, side, pelvis)
        R = blend_to(R_swing, heading_frame(R_swing, pelvis), w[:, k])
        R = rot.rate_limit_matrices(rot.smooth_matrices(R, sigma), config.foot_turn_rate_max_rad_s / human.fps)
        frames[f"{side}_foot"] = R
        zs = (1.0 - w[:, k]) * np.maximum(sole[:, k], 0.0) * g * config.bone_scale(f"{side}_ankle")
        z = zs + ROBOT_ANKLE_ABOVE_SOLE_M + config.robot_sole_clearance_m
        if sole_local is not None and side in sole_local:
            pts, radius = sole_local[side]
            low = np.min(np.einsum("tj,nj->tn", R[:, 2, :], pts), axis=1) - radius  # lowest sole point vs ankle
            z = np.maximum(z, -low + config.robot_sole_clearance_m)
        heights[f"{side}_ankle"] = z
    return frames, heights


def _present_joint(bt, names: list[str]) -> str:
    """The human joint a body follows. A joint the clip lacks (spine3 of a rig with one spine joint) is
    replaced by its nearest SMPL ancestor that it has, for a body that needs no position from it (its
    position weights are zero); a missing joint whose position is tracked is an error."""
    j = bt.human
    if j in names:
        return j
    if bt.w1[0] <= 0 and bt.w2[0] <= 0 and j in SMPL_JOINT_NAMES:
        p = SMPL_PARENTS[SMPL_JOINT_NAMES.index(j)]
        while p >= 0 and SMPL_JOINT_NAMES[p] not in names:
            p = SMPL_PARENTS[p]
        if p >= 0:
            return SMPL_JOINT_NAMES[p]
    raise ValueError(f"human joint '{j}' (for robot body '{bt.body}') not in the clip")


def build_targets(human, config, sole_local: dict | None = None) -> Targets:
    """Targets per config body, world frame. ``sole_local``: per foot side, (sole points in the foot
    frame, radius) (from :func:`wmlabel.retarget.quality.sole_points_local`); with it, a swing foot's
    target is raised until its tilted sole clears the floor."""
    names = list(human.joint_names)
    P = filtered_keypoints(human, config)
    S, scales = scale_positions(human, config, P)
    T = human.num_frames
    stance = stance_mask(human, config, P)
    frames = trunk_frames(P, names)
    sigma = config.orientation_sigma_s * human.fps
    frames = {k: rot.smooth_matrices(v, sigma) for k, v in frames.items()}
    feet, foot_z = foot_targets(human, config, P, frames["pelvis"], stance, sole_local, scales["global_g"])
    frames.update(feet)
    locked = {}
    if config.foot_lock:
        for k, side in enumerate(("left", "right")):
            locked[f"{side}_ankle"] = lock_stance_xy(S[:, names.index(f"{side}_ankle"), :2], stance[:, k])
    B = len(config.bodies)
    pos = np.zeros((T, B, 3))
    rots = np.broadcast_to(np.eye(3), (T, B, 3, 3)).copy()
    for b, bt in enumerate(config.bodies):
        pos[:, b] = S[:, names.index(_present_joint(bt, names))]
        if bt.human in foot_z:
            pos[:, b, 2] = foot_z[bt.human]
        if bt.human in locked:
            pos[:, b, :2] = locked[bt.human]
        if bt.frame:
            rots[:, b] = frames[bt.frame]
    root = names.index("pelvis") if "pelvis" in names else list(human.joint_parents).index(-1)
    return Targets(
        pos=pos,
        rot=rots,
        stance=stance,
        scales=scales,
        contact_weight=stance_weight(stance, human.fps, config.stance_blend_s),
        root_speed_max_m_s=root_speed_bound(S[:, root], human.fps, config),
    )


def root_speed_bound(root_target_m: np.ndarray, fps: float, config) -> np.ndarray:
    """(T, 3) the robot root's speed bound per world axis (m/s): ``root_speed_factor`` × the scaled
    human pelvis' speed along that axis (its maximum over ±``root_speed_window_s``) +
    ``root_speed_margin_m_s`` / √3 (so the bound on the speed itself exceeds the human's by at most the
    margin). The robot may lag or lead its target, but never moves much faster than the human it copies."""
    from scipy.ndimage import maximum_filter1d

    p = np.asarray(root_target_m, dtype=np.float64)
    v = np.zeros_like(p)
    v[1:] = np.abs(np.diff(p, axis=0)) * fps
    v = maximum_filter1d(v, _odd_frames(2.0 * config.root_speed_window_s, fps), axis=0, mode="nearest")
    return config.root_speed_factor * v + config.root_speed_margin_m_s / np.sqrt(3.0)
