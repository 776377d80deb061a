"""The ``lean`` demo: shift onto the left foot, lift the right one, lean on a wall on the left by elbow or shoulder."""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.body import SmplBody, pose_clip, ramp, time_grid
from wmlabel.demo.clip import SmplClip, provenance
from wmlabel.demo.design import DEFAULT_FPS, G1_FOOT_Y_M, LIMB_SCALE, ROOT_XY_SCALE
from wmlabel.demo.limbs import (
    arm_down,
    arms_relaxed,
    elbow_flex,
    knee_raise_angle,
    leg_chain_3d,
    rest_ankles,
    spread_trunk,
    standing_pelvis_z,
)

#: final roll (rad) toward the wall about the support ankle, per lean contact. The contact must come
#: before the CoM leaves the support foot (it leaves at about 0.08 rad for the elbow stance, 0.11 for the
#: shoulder one): the arm's outer surface moves ≈ 0.9 m/rad, so over the last ≈ 0.03 rad of roll it
#: crosses the 2 cm contact distance and the SEAT_PRESS_M-like 1 cm press, while the CoM ends ≈ 2 cm
#: past the sole's edge — the wall, not the foot, then holds the lean
LEAN_ROLL_RAD = {"elbow": 0.11, "shoulder": 0.14}
#: when the leaning arm is brought out (s): done before the roll, so the roll alone closes the last gap
LEAN_ARM_S = (2.3, 3.3)
#: default wall distance (m, robot frame) per lean contact: where the retargeted G1's arm surface is at
#: the end of the LEAN_ROLL_RAD roll, less a 1 cm press (the elbow reaches further out than the shoulder);
#: ``tests/test_demo.py`` checks that no geom ends deeper than the documented tolerance
LEAN_WALL_DISTANCE_M = {"elbow": 0.56, "shoulder": 0.425}


def make_lean(
    raise_m: float = 0.2,
    contact: str = "elbow",
    wall_distance_m: float | None = None,
    duration_s: float = 6.5,
    fps: float = DEFAULT_FPS,
    clip_id: str | None = None,
):
    """Shift onto the left foot (1–2 s), lift the right foot by ``raise_m`` (robot frame, 2–3 s), lean
    left onto a wall by the elbow or the shoulder (3–4.3 s), hold."""
    from wmlabel.scene import preset

    if wall_distance_m is None:
        wall_distance_m = LEAN_WALL_DISTANCE_M[contact]
    params = {
        "raise_m": raise_m,
        "contact": contact,
        "wall_distance_m": wall_distance_m,
        "duration_s": duration_s,
        "fps": fps,
    }
    scene = preset("wall", distance_m=wall_distance_m, side="left")
    body = SmplBody()
    t = time_grid(duration_s, fps)
    T = len(t)
    ankles = rest_ankles(body)
    # the free foot lifts before the lean: rolling the body toward the wall about the support ankle
    # would otherwise raise it off the floor while still "in stance", dragging the retarget
    shift = ramp(t, 1.0, 2.0)
    lift = ramp(t, 2.0, 3.0)
    lean = ramp(t, 3.0, 4.3)
    elbow = contact == "elbow"
    gamma = LEAN_ROLL_RAD[contact] * lean  # roll toward the wall about the left ankle (rad)
    # standing pelvis, shifted over the left foot
    stand_z = standing_pelvis_z(body) - 0.01
    left_a = ankles["left"]
    # the weight goes over the *robot's* left foot: the G1 stands wider than the human (hip bones
    # scaled 1.4), so the human pelvis shifts past its own ankle to bring the G1's CoM over its sole
    shift_y = (G1_FOOT_Y_M + 0.045) / ROOT_XY_SCALE  # + the free leg hanging on the other side
    pelvis0 = np.stack([np.zeros(T), shift * shift_y, np.full(T, stand_z)], axis=1)
    # roll everything above the left ankle by gamma about the ankle (x axis)
    Rg = rot.matrix_about("x", -gamma)
    rel = pelvis0 - left_a
    pelvis = left_a + np.einsum("tij,tj->ti", Rg, rel)
    R: dict[str, np.ndarray] = {}
    hip_roll = 0.06 * shift  # a little hip roll as the weight goes over the left leg
    R_pelvis = Rg @ rot.matrix_about("x", -hip_roll)
    R["pelvis"] = R_pelvis
    spread_trunk(R, R_pelvis, np.zeros(T), trunk_roll=hip_roll)
    # left (support) leg: straight-ish, from the pelvis to the pinned ankle; foot flat
    leg_chain_3d(body, "left", pelvis, R_pelvis, np.broadcast_to(left_a, (T, 3)), R)
    la, ra = body.idx("left_ankle"), body.idx("right_ankle")
    R_base = dict(R)

    def build(a_lift: float) -> SmplClip:
        R = dict(R_base)
        _free_leg(R, Rg, hip_roll, a_lift * lift)
        # arms: the right one relaxed; the left one abducted toward the wall, elbow bent (elbow lean) or
        # kept hanging with the shoulder against the wall (shoulder lean)
        R_trunk = R["spine3"]
        arms_relaxed(R, T, R_trunk, forward_rad=0.1, elbow_rad=0.3, abduction_rad=0.12)
        _leaning_arm(R, R_trunk, ramp(t, *LEAN_ARM_S), elbow)
        name = clip_id or f"demo_lean_{contact}_{int(round(raise_m * 100)):02d}cm"
        return pose_clip(body, name, fps, R, pelvis, lambda pos: left_a - pos[:, la], provenance("lean", params))

    # the roll toward the wall already lifts the free foot a little: aim the knee raise so that the
    # final lift is raise_m for the robot (raise_m / LIMB_SCALE for the human)
    want = raise_m / LIMB_SCALE
    aim = want
    for _ in range(6):
        clip = build(knee_raise_angle(body, max(aim, 0.0)))
        ends = body.fk(clip.poses[[0, -1]], clip.trans[[0, -1]])
        got = float(ends[1, ra, 2] - ends[0, ra, 2])
        if abs(got - want) < 2e-3:
            break
        aim -= got - want
    return clip, scene


def _leaning_arm(R: dict, R_trunk: np.ndarray, k: np.ndarray, elbow: bool) -> None:
    """The left arm brought out to the wall as ``k`` goes 0 → 1: abducted with the elbow bent (elbow lean), or
    in front of the body with the forearm across the belly (shoulder lean)."""
    if elbow:
        ab = 0.12 + 0.75 * k
        flex = 0.3 + 1.5 * k
        upper = R_trunk @ rot.matrix_about("y", -0.35 * k) @ arm_down("left", ab)
        R["left_shoulder"] = upper
        R["left_elbow"] = upper @ elbow_flex("left", flex)
        R["left_wrist"] = R["left_elbow"]
    else:
        # upper arm brought in front of the body and the forearm across the belly, so that the
        # shoulder (upper-arm capsule), not the elbow, is what reaches the wall
        # (the last factor turns the upper arm about its own axis: internal rotation, forearm inward)
        upper = (
            R_trunk
            @ rot.matrix_about("y", -0.45 * k)
            @ arm_down("left", 0.12 - 0.55 * k)
            @ rot.matrix_about("y", 1.0 * k)
        )
        R["left_shoulder"] = upper
        R["left_elbow"] = upper @ elbow_flex("left", 0.3 + 1.3 * k)
        R["left_wrist"] = R["left_elbow"]


def _free_leg(R: dict, R_roll: np.ndarray, hip_roll: np.ndarray, flex: np.ndarray) -> None:
    """The right (free) leg: follows the body's roll ``R_roll``, then hip and knee flex by ``flex`` (rad) to lift
    the foot."""
    R["right_hip"] = R_roll @ rot.matrix_about("x", -0.5 * hip_roll) @ rot.matrix_about("y", -flex)
    R["right_knee"] = R["right_hip"] @ rot.matrix_about("y", 1.6 * flex)
    R["right_ankle"] = R["right_knee"] @ rot.matrix_about("y", -0.6 * flex)
