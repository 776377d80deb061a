"""Posing the SMPL body's limbs and trunk for the demo: planted legs by two-link IK, trunk pitch/roll, arm poses.

Each helper fills global segment rotations (world ← rest-in-world axes) into a dict ``R`` keyed by SMPL joint name,
per frame (leading axis T). World frame Z-up, facing +x, left = +y; angles in radians.
"""

from __future__ import annotations

import math

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.body import SmplBody, ramp
from wmlabel.demo.design import ROOT_XY_SCALE, ROOT_Z_SCALE


def leg_ik(hip: np.ndarray, ankle: np.ndarray, L1: float, L2: float) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal two-link IK (world x–z), knee in front: (thigh, shank) pitch angles about +y.

    A segment's pitch p rotates its rest (downward) direction by ``rot.matrix_about("y", p)``: negative p swings a
    downward segment forward. Returns p for the thigh and for the shank, shape (T,)."""
    d = ankle - hip
    dx, dz = d[..., 0], d[..., 2]
    dist = np.clip(np.hypot(dx, dz), 1e-6, L1 + L2 - 1e-6)
    # angle of hip→ankle from straight down, forward positive
    phi = np.arctan2(dx, -dz)
    a = np.arccos(np.clip((L1**2 + dist**2 - L2**2) / (2 * L1 * dist), -1, 1))  # thigh ahead of the hip→ankle line
    b = np.arccos(np.clip((L2**2 + dist**2 - L1**2) / (2 * L2 * dist), -1, 1))  # shank behind it
    thigh_fwd = phi + a
    shank_fwd = phi - b
    return -thigh_fwd, -shank_fwd


def arm_down(side: str, abduction_rad=0.0) -> np.ndarray:
    """Upper-arm global rotation: the T-pose arm turned down along the body, then abducted."""
    sgn = 1.0 if side == "left" else -1.0
    return rot.matrix_about("x", -sgn * (math.pi / 2 - np.asarray(abduction_rad)))


def leg_chain(
    body: SmplBody, side: str, pelvis_pos: np.ndarray, R_pelvis: np.ndarray, ankle_world: np.ndarray, R: dict
) -> None:
    """Fill thigh / shank / flat-foot globals of a planted leg whose ankle is at ``ankle_world``."""
    hip_rest = body.J[body.idx(f"{side}_hip")] - body.J[0]
    hip = pelvis_pos + np.einsum("tij,j->ti", R_pelvis, hip_rest)
    L1 = float(np.linalg.norm(body.bone(f"{side}_knee")[[0, 2]]))
    L2 = float(np.linalg.norm(body.bone(f"{side}_ankle")[[0, 2]]))
    # the rest bones lean slightly; correct the pitch by their rest angle
    off_t = math.atan2(body.bone(f"{side}_knee")[0], -body.bone(f"{side}_knee")[2])
    off_s = math.atan2(body.bone(f"{side}_ankle")[0], -body.bone(f"{side}_ankle")[2])
    p_thigh, p_shank = leg_ik(hip, ankle_world, L1, L2)
    R[f"{side}_hip"] = rot.matrix_about("y", p_thigh + off_t)
    R[f"{side}_knee"] = rot.matrix_about("y", p_shank + off_s)
    R[f"{side}_ankle"] = np.broadcast_to(np.eye(3), R_pelvis.shape)  # flat foot, facing +x


def rest_ankles(body: SmplBody, pelvis_xy=(0.0, 0.0)) -> dict[str, np.ndarray]:
    """Ankle positions of the rest stance with the pelvis above ``pelvis_xy`` and the floor at z = 0."""
    floor = body.J[body.idx("left_ankle"), 2] - body.skel.ankle_height_m
    out = {}
    for side in ("left", "right"):
        a = body.J[body.idx(f"{side}_ankle")] - body.J[0]
        out[side] = np.array([pelvis_xy[0] + a[0], pelvis_xy[1] + a[1], body.J[body.idx(f"{side}_ankle"), 2] - floor])
    return out


def standing_pelvis_z(body: SmplBody) -> float:
    floor = body.J[body.idx("left_ankle"), 2] - body.skel.ankle_height_m
    return float(body.J[0, 2] - floor)


def sit_down(
    body: SmplBody,
    t: np.ndarray,
    t0: float,
    t1: float,
    seat_pelvis_x_r: float,
    seat_pelvis_z_r: float,
    seated_pitch: np.ndarray | float = 0.0,
):
    """Shared sit-down: pelvis target (human frame) and trunk/pelvis pitch over time."""
    s = ramp(t, t0, t1)
    stand_z = standing_pelvis_z(body) - 0.01  # knees soft
    px = s * (seat_pelvis_x_r / ROOT_XY_SCALE)
    pz = stand_z + s * (seat_pelvis_z_r / ROOT_Z_SCALE - stand_z)
    # lean forward while descending (keeps the CoM over the feet), back up once seated
    bell = np.sin(np.pi * np.clip((t - t0) / (t1 - t0 + 0.6), 0, 1)) ** 2
    trunk_pitch = 0.55 * bell
    pelvis_pitch = 0.35 * bell + np.asarray(seated_pitch) * ramp(t, t1 - 0.2, t1 + 0.6)
    return np.stack([px, np.zeros_like(px), pz], axis=1), pelvis_pitch, trunk_pitch


def spread_trunk(R: dict, R_pelvis: np.ndarray, trunk_pitch: np.ndarray, trunk_roll: np.ndarray | float = 0.0) -> None:
    """Spread a trunk pitch (about +y, forward positive) and roll over spine1..3, neck, head."""
    tr = np.asarray(trunk_roll) * np.ones_like(trunk_pitch)
    for k, n in enumerate(("spine1", "spine2", "spine3")):
        f = (k + 1) / 3.0
        R[n] = rot.matrix_about("x", tr * f) @ rot.matrix_about("y", trunk_pitch * f) @ R_pelvis
    R["neck"] = R["spine3"]
    R["head"] = R["spine3"]


def arms_relaxed(
    R: dict,
    T: int,
    R_trunk: np.ndarray,
    forward_rad: np.ndarray | float = 0.15,
    elbow_rad: np.ndarray | float = 0.3,
    abduction_rad: float = 0.12,
) -> None:
    fwd = np.asarray(forward_rad) * np.ones(T)
    for side in ("left", "right"):
        upper = R_trunk @ rot.matrix_about("y", -fwd) @ arm_down(side, abduction_rad)
        R[f"{side}_collar"] = R_trunk
        R[f"{side}_shoulder"] = upper
        # elbow flexion: the forearm swings forward about the upper arm's left axis
        R[f"{side}_elbow"] = upper @ elbow_flex(side, np.asarray(elbow_rad) * np.ones(T))
        R[f"{side}_wrist"] = R[f"{side}_elbow"]


def arms_on_belly(R: dict, R_trunk: np.ndarray, k: np.ndarray, forward_rad: np.ndarray, elbow_rad: np.ndarray) -> None:
    """Blend (k: 0 → 1) both arms from a relaxed pose (``forward_rad``, ``elbow_rad``, as
    :func:`arms_relaxed`) into forearms folded across the belly: upper arm a little further forward,
    turned in about its own axis, elbow bent more — the hands stay on the body, off the bed."""
    for side in ("left", "right"):
        sgn = 1.0 if side == "left" else -1.0
        upper = (
            R_trunk
            @ rot.matrix_about("y", -(forward_rad + 0.15 * k))
            @ arm_down(side, 0.12 - 0.05 * k)
            @ rot.matrix_about("y", sgn * 0.9 * k)
        )
        R[f"{side}_shoulder"] = upper
        R[f"{side}_elbow"] = upper @ elbow_flex(side, elbow_rad + 0.3 * k)
        R[f"{side}_wrist"] = R[f"{side}_elbow"]


def elbow_flex(side: str, angle) -> np.ndarray:
    """Local elbow flexion in rest-in-world axes: the T-pose forearm (along ±y) turned forward (+x)."""
    sgn = 1.0 if side == "left" else -1.0
    return rot.matrix_about("z", -sgn * np.asarray(angle))


def leg_chain_3d(
    body: SmplBody, side: str, pelvis: np.ndarray, R_pelvis: np.ndarray, ankle_world: np.ndarray, R: dict
) -> None:
    """A planted leg when the body is rolled: sagittal IK in the leg's own (rolled) plane, flat foot."""
    hip_rest = body.J[body.idx(f"{side}_hip")] - body.J[0]
    hip = pelvis + np.einsum("tij,j->ti", R_pelvis, hip_rest)
    d = ankle_world - hip
    roll = np.arctan2(d[:, 1], -d[:, 2])  # lateral swing of the hip→ankle line
    Rr = rot.matrix_about("x", roll)
    # work in the rolled plane: express the ankle relative to the hip, un-rolled
    d_local = np.einsum("tji,tj->ti", Rr, d)
    L1 = float(np.linalg.norm(body.bone(f"{side}_knee")))
    L2 = float(np.linalg.norm(body.bone(f"{side}_ankle")))
    p_thigh, p_shank = leg_ik(np.zeros_like(d_local), d_local, L1, L2)
    R[f"{side}_hip"] = Rr @ rot.matrix_about("y", p_thigh)
    R[f"{side}_knee"] = Rr @ rot.matrix_about("y", p_shank)
    R[f"{side}_ankle"] = np.broadcast_to(np.eye(3), R_pelvis.shape)


def knee_raise_angle(body: SmplBody, raise_human_m: float) -> float:
    """Hip flexion a (knee 1.6a, ankle −0.6a relative) that lifts the ankle by ``raise_human_m``."""
    L1 = float(np.linalg.norm(body.bone("right_knee")))
    L2 = float(np.linalg.norm(body.bone("right_ankle")))
    lo, hi = 0.0, 1.6
    for _ in range(50):
        a = 0.5 * (lo + hi)
        # thigh pitched forward by a, shank by a − 1.6a = −0.6a (backwards relative to vertical)
        rise = (L1 + L2) - (L1 * math.cos(a) + L2 * math.cos(0.6 * a))
        lo, hi = (a, hi) if rise < raise_human_m else (lo, a)
    return 0.5 * (lo + hi)
