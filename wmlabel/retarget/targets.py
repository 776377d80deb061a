"""Robot keypoint targets from a human clip: bone-wise scaling, frames built from positions, stance.

All outputs are in the world frame (Z-up, m), per frame, ready for the IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmlabel.ingest.skeleton import NEUTRAL_ANKLE_HEIGHT_M, NEUTRAL_STATURE_M, NEUTRAL_TOE_HEIGHT_M
from wmlabel.motion import finite_difference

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


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def frame_from_left_up(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation with z = up, y = left (orthogonalised), x = y × z (forward)."""
    z = _unit(up)
    y = _unit(left - z * np.sum(left * z, axis=-1, keepdims=True))
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def _rot_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1
    return R


def _rot_y(p):
    c, s = np.cos(p), np.sin(p)
    R = np.zeros(p.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 2, 0], R[..., 2, 2], R[..., 1, 1] = c, s, -s, c, 1
    return R


def scale_positions(human, config) -> tuple[np.ndarray, dict]:
    """Bone-wise scaled human joint positions (T, J, 3): root by (root_xy, root_z)·g, every other
    joint = its parent's target + bone_scale · g · (human bone), g = reference height / subject height."""
    g = config.reference_height_m / float(human.subject_height_m)
    P = human.joint_pos_m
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
    return out, {"global_g": g, "root_xy": config.root_xy * g, "root_z": config.root_z * g, "bones": bones,
                 "reference_height_m": config.reference_height_m, "subject_height_m": float(human.subject_height_m)}


def _depth(parents, j):
    d = 0
    while parents[j] >= 0:
        j = parents[j]
        d += 1
    return d


def human_sole_heights(human) -> np.ndarray:
    """(T, 2) estimated sole height (m) of the left / right human foot."""
    ing = human.metadata.get("ingest", {}) if isinstance(human.metadata, dict) else {}
    s = human.subject_height_m / NEUTRAL_STATURE_M
    ah = float(ing.get("ankle_height_m", NEUTRAL_ANKLE_HEIGHT_M * s))
    th = float(ing.get("toe_height_m", NEUTRAL_TOE_HEIGHT_M * s))
    names = human.joint_names
    out = []
    for side in ("left", "right"):
        z = human.joint_pos_m[:, names.index(f"{side}_ankle"), 2] - ah
        if f"{side}_foot" in names:
            z = np.minimum(z, human.joint_pos_m[:, names.index(f"{side}_foot"), 2] - th)
        out.append(z)
    return np.stack(out, axis=1)


def stance_mask(human, config) -> np.ndarray:
    """(T, 2) bool: a human foot is in stance when its sole is within ``stance_height_m`` of the floor
    and its ankle moves slower than ``stance_speed_m_s``."""
    names = human.joint_names
    sole = human_sole_heights(human)
    out = []
    for k, side in enumerate(("left", "right")):
        v = finite_difference(human.joint_pos_m[:, names.index(f"{side}_ankle")], human.fps)
        out.append((np.linalg.norm(v, axis=-1) < config.stance_speed_m_s) & (sole[:, k] < config.stance_height_m))
    return np.stack(out, axis=1)


def lock_stance_xy(xy: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """(T, 2) foot target with every contiguous stance run held at the run's mean position, and the
    swing frames between runs shifted linearly so the track stays continuous (no skate in stance)."""
    out = np.array(xy, dtype=np.float64)
    T = len(out)
    runs = []
    t = 0
    while t < T:
        if stance[t]:
            u = t
            while u + 1 < T and stance[u + 1]:
                u += 1
            runs.append((t, u))
            t = u + 1
        else:
            t += 1
    if not runs:
        return out
    offs = np.zeros((T, 2))
    anchors = []  # (frame, offset) at run ends, to blend the swing frames in between
    for a, b in runs:
        mean = xy[a : b + 1].mean(axis=0)
        offs[a : b + 1] = mean - xy[a : b + 1]
        anchors += [(a, mean - xy[a]), (b, mean - xy[b])]
    frames = np.array([f for f, _ in anchors], dtype=float)
    vals = np.array([o for _, o in anchors])
    swing = ~np.asarray(stance, dtype=bool)
    ts = np.flatnonzero(swing)
    for c in range(2):
        offs[ts, c] = np.interp(ts, frames, vals[:, c])
    return out + offs


def build_targets(human, config, sole_local: dict | None = None) -> Targets:
    """Targets per config body. ``sole_local``: per foot side, (sole points in the foot frame, radius)
    (from :func:`wmlabel.retarget.quality.sole_points_local`); with it, a swing foot's target is raised
    until its tilted sole clears the floor."""
    names = list(human.joint_names)
    S, scales = scale_positions(human, config)
    T = human.num_frames
    P = human.joint_pos_m
    stance = stance_mask(human, config)
    sole = human_sole_heights(human)
    g = scales["global_g"]

    def j(n):
        return names.index(n)

    frames = {}
    frames["pelvis"] = frame_from_left_up(P[:, j("left_hip")] - P[:, j("right_hip")],
                                         (P[:, j("spine1")] if "spine1" in names else P[:, j("left_shoulder")] / 2 + P[:, j("right_shoulder")] / 2) - P[:, j("pelvis")])
    top = "neck" if "neck" in names else ("head" if "head" in names else None)
    base = "spine3" if "spine3" in names else "pelvis"
    up = (P[:, j(top)] - P[:, j(base)]) if top else (P[:, j("left_shoulder")] + P[:, j("right_shoulder")]) / 2 - P[:, j("pelvis")]
    frames["torso"] = frame_from_left_up(P[:, j("left_shoulder")] - P[:, j("right_shoulder")], up)
    pelvis_yaw = np.arctan2(frames["pelvis"][:, 1, 0], frames["pelvis"][:, 0, 0])
    ing = human.metadata.get("ingest", {}) if isinstance(human.metadata, dict) else {}
    s = human.subject_height_m / NEUTRAL_STATURE_M
    rest_pitch = np.arctan2(float(ing.get("ankle_height_m", NEUTRAL_ANKLE_HEIGHT_M * s)) - float(ing.get("toe_height_m", NEUTRAL_TOE_HEIGHT_M * s)),
                            _REST_FOOT_LENGTH_OVER_HEIGHT * human.subject_height_m)
    foot_z = {}
    for k, side in enumerate(("left", "right")):
        a = P[:, j(f"{side}_ankle")]
        pel_left = frames["pelvis"][:, :, 1]
        if f"{side}_foot" in names:
            d = _unit(P[:, j(f"{side}_foot")] - a)
            # foot frame: forward along ankle→toe (less the rest pitch), left from the pelvis (a foot's
            # own roll is not observable from two points); yaw stays defined when the foot points down
            y = _unit(pel_left - d * np.sum(pel_left * d, axis=-1, keepdims=True))
            x = d
            z = np.cross(x, y)
            R_swing = np.stack([x, y, z], axis=-1) @ _rot_y(np.full(T, -rest_pitch))
            fx = R_swing[:, :, 0]
            horiz = np.linalg.norm(fx[:, :2], axis=-1)
            yaw = np.where(horiz > 0.3, np.arctan2(fx[:, 1], fx[:, 0]), pelvis_yaw)
        else:
            R_swing = _rot_z(pelvis_yaw)
            yaw = pelvis_yaw
        # the sole gives way to the ground: flat (heading only) in stance, the human's foot in the air
        frames[f"{side}_foot"] = np.where(stance[:, k, None, None], _rot_z(yaw), R_swing)
        # ankle height: the human's scaled sole height (never below the floor) + the robot's ankle height
        zs = np.where(stance[:, k], 0.0, np.maximum(sole[:, k], 0.0) * g * config.bone_scale(f"{side}_ankle"))
        z = zs + ROBOT_ANKLE_ABOVE_SOLE_M + config.robot_sole_clearance_m
        if sole_local is not None and side in sole_local:
            pts, radius = sole_local[side]
            # lowest sole point of the target orientation relative to the ankle origin
            low = np.min(np.einsum("tj,nj->tn", frames[f"{side}_foot"][:, 2, :], pts), axis=1) - radius
            z = np.maximum(z, -low + config.robot_sole_clearance_m)
        foot_z[f"{side}_ankle"] = z
    B = len(config.bodies)
    locked = {f"{side}_ankle": lock_stance_xy(S[:, j(f"{side}_ankle"), :2], stance[:, k]) for k, side in enumerate(("left", "right"))} if config.foot_lock else {}
    pos = np.zeros((T, B, 3))
    rots = np.broadcast_to(np.eye(3), (T, B, 3, 3)).copy()
    for b, bt in enumerate(config.bodies):
        if bt.human not in names:
            raise ValueError(f"human joint '{bt.human}' (for robot body '{bt.body}') not in the clip")
        pos[:, b] = S[:, j(bt.human)]
        if bt.human in foot_z:
            pos[:, b, 2] = foot_z[bt.human]
        if bt.human in locked:
            pos[:, b, :2] = locked[bt.human]
        if bt.frame:
            rots[:, b] = frames[bt.frame]
    return Targets(pos=pos, rot=rots, stance=stance, scales=scales)
