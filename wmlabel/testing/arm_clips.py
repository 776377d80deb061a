"""Arm-heavy human clips for retarget tests and benchmarks: fast arm swings, arms overhead, reaching across
the body, all while stepping and squatting (the legs keep their usual work).

Built as SMPL parameters (axis-angle per joint, SMPL's own joint frames: x = the subject's left, y = up,
z = forward, in the rest T-pose) and turned into a :class:`~wmlabel.motion.HumanMotion` by the same
forward kinematics as the readers (:func:`wmlabel.ingest.skeleton.human_motion_from_smpl`): world Z-up,
metres, the subject facing world −y at frame 0 and turning slowly.
"""

from __future__ import annotations

import numpy as np

# SMPL body-pose rows (the 21 joints after the pelvis)
L_HIP, R_HIP, SPINE1, L_KNEE, R_KNEE, SPINE2, L_ANKLE, R_ANKLE, SPINE3 = 0, 1, 2, 3, 4, 5, 6, 7, 8
L_COLLAR, R_COLLAR, L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = 12, 13, 15, 16, 17, 18, 19, 20

#: clip name → what it exercises
ARM_CLIPS = {
    "arm_swing_fast": "both arms swung forward and back at 1.6 Hz through ±1.2 rad, elbows bending, while stepping",
    "arms_overhead": "both arms raised sideways from the hips to overhead and down again, with a squat",
    "reach_across": "each hand reaching across the body to the far shoulder and far hip, torso twisting",
    "squat_arms_forward": "deep squats with both arms raised forward to horizontal and lowered, then a step",
}


def _stepping_legs(t: np.ndarray, bp: np.ndarray, hz: float = 0.8, squat: float = 0.0) -> None:
    """Steps in place (hip flexion and knee bend alternating left / right) plus an optional slow squat."""
    s = np.sin(2 * np.pi * hz * t)
    bp[:, L_HIP, 0] = -0.45 * np.clip(s, 0, None)
    bp[:, R_HIP, 0] = -0.45 * np.clip(-s, 0, None)
    bp[:, L_KNEE, 0] = 0.8 * np.clip(s, 0, None)
    bp[:, R_KNEE, 0] = 0.8 * np.clip(-s, 0, None)
    if squat:
        d = squat * 0.5 * (1 - np.cos(2 * np.pi * 0.25 * t))
        for h, k, a in ((L_HIP, L_KNEE, L_ANKLE), (R_HIP, R_KNEE, R_ANKLE)):
            bp[:, h, 0] += -d
            bp[:, k, 0] += 2 * d
            bp[:, a, 0] += -d


def arm_clip(name: str, seconds: float = 8.0, fps: float = 30.0, height_m: float = 1.75):
    """One of :data:`ARM_CLIPS` as a HumanMotion of ``seconds`` at ``fps``."""
    from wmlabel import rotations as rot
    from wmlabel.ingest.skeleton import human_motion_from_smpl, neutral_skeleton

    if name not in ARM_CLIPS:
        raise ValueError(f"unknown arm clip '{name}' (known: {', '.join(ARM_CLIPS)})")
    T = int(round(seconds * fps))
    t = np.arange(T) / fps
    bp = np.zeros((T, 21, 3))
    squat = 0.0
    if name == "arm_swing_fast":
        w = np.sin(2 * np.pi * 1.6 * t)
        down = 1.25  # arms hang: left arm turned about z by −1.25, right by +1.25
        bp[:, L_SHOULDER] = np.stack([-1.2 * w, 0 * t, -down + 0 * t], 1)
        bp[:, R_SHOULDER] = np.stack([1.2 * w, 0 * t, down + 0 * t], 1)
        bp[:, L_ELBOW, 1] = 0.9 + 0.6 * np.clip(w, 0, None)
        bp[:, R_ELBOW, 1] = -(0.9 + 0.6 * np.clip(-w, 0, None))
        bp[:, SPINE2, 1] = 0.25 * w
        _stepping_legs(t, bp)
    elif name == "arms_overhead":
        lift = 0.5 * (1 - np.cos(2 * np.pi * 0.35 * t))  # 0: arms down, 1: overhead
        ang = -1.3 + 2.7 * lift
        bp[:, L_SHOULDER, 2] = ang
        bp[:, R_SHOULDER, 2] = -ang
        bp[:, L_COLLAR, 2] = 0.25 * lift
        bp[:, R_COLLAR, 2] = -0.25 * lift
        bp[:, L_ELBOW, 1] = 0.4 * (1 - lift)
        bp[:, R_ELBOW, 1] = -0.4 * (1 - lift)
        squat = 0.6
        _stepping_legs(t, bp, hz=0.0, squat=squat)
    elif name == "squat_arms_forward":
        lift = 0.5 * (1 - np.cos(2 * np.pi * 0.25 * t))  # in phase with the squat
        hang = rot.rotation_from_wxyz(rot.quat_from_rotvec([0.0, 0.0, -1.3]))
        for side, sh, el in ((1.0, L_SHOULDER, L_ELBOW), (-1.0, R_SHOULDER, R_ELBOW)):
            hang = rot.rotation_from_wxyz(rot.quat_from_rotvec([0.0, 0.0, -1.3 * side]))
            fwd = rot.rotation_from_wxyz(rot.quat_from_rotvec(np.outer(-1.5 * lift, [1.0, 0.0, 0.0])))
            bp[:, sh] = (fwd * hang).as_rotvec()
            bp[:, el, 1] = side * (0.2 + 0.5 * np.sin(2 * np.pi * 0.9 * t) ** 2)
        squat = 0.9
        _stepping_legs(t, bp, hz=0.0, squat=squat)
        bp[:, SPINE1, 0] = 0.3 * lift  # the torso leans forward in the squat
    else:  # reach_across
        ph = 2 * np.pi * 0.45 * t
        left = np.clip(np.sin(ph), 0, None)  # left hand reaches while sin > 0, right hand otherwise
        right = np.clip(-np.sin(ph), 0, None)
        low = 0.5 * (1 + np.sin(0.5 * ph))  # alternate the far shoulder (0) and the far hip (1)
        # left arm: from hanging (z −1.25) to forward and across (about y, then down for the hip)
        bp[:, L_SHOULDER, 1] = -2.0 * left
        bp[:, L_SHOULDER, 2] = -1.25 * (1 - left) - 0.7 * low * left
        bp[:, R_SHOULDER, 1] = 2.0 * right
        bp[:, R_SHOULDER, 2] = 1.25 * (1 - right) + 0.7 * low * right
        bp[:, L_ELBOW, 1] = 0.3 + 1.2 * left * (1 - low)
        bp[:, R_ELBOW, 1] = -(0.3 + 1.2 * right * (1 - low))
        bp[:, SPINE2, 1] = -0.35 * left + 0.35 * right
        bp[:, SPINE3, 1] = -0.2 * left + 0.2 * right
        _stepping_legs(t, bp, hz=0.45)
    yaw = 0.15 * t
    turn = rot.rotation_from_wxyz(rot.quat_from_rotvec(np.outer(yaw, [0.0, 0.0, 1.0])))
    go = (turn * rot.rotation_from_wxyz(rot.quat_from_rotvec([np.pi / 2, 0.0, 0.0]))).as_rotvec()
    tr = np.zeros((T, 3))
    tr[:, 2] = 0.92
    h = human_motion_from_smpl(go, bp, tr, fps, name, neutral_skeleton(height_m))
    # the body drops with the legs: the lower ankle stays at its frame-0 height (feet on the floor)
    ankles = [h.joint_names.index(f"{s}_ankle") for s in ("left", "right")]
    low = h.joint_pos_m[:, ankles, 2].min(axis=1)
    h.joint_pos_m[..., 2] -= (low - low[0])[:, None]
    return h
