"""Built-in demo motions: synthetic human motions in SMPL parameters for the paper's three tasks.

* ``sit``  — stand, sit down onto a chair (parameter ``seat_height_m``), stay seated;
* ``lie``  — sit on a bed's edge, then lie back onto its raised back (parameter ``incline_deg``);
* ``lean`` — shift the weight onto the left foot, lift the free right foot (parameter ``raise_m``),
  then lean on a wall on the left by the elbow or the shoulder (``contact``).

Real sitting/lying/leaning recordings with scene geometry are not freely redistributable, so the
project makes its own. Each clip is written as an AMASS-style ``.npz`` (``poses`` (T, 72) axis-angle,
``trans`` (T, 3), ``betas``, ``gender``, ``mocap_framerate``; Z-up world) so it goes through the real
ingest → retarget → smooth → annotate path; a ``provenance`` entry marks it ``synthetic``.

Frames and scenes. The human faces world +x with the left side at +y and starts with the pelvis
above the origin, as the robot does. The scenes are the **robot-frame** presets of the paper's
conditions (the conditions are robot conditions: a 0.25 m chair is 0.25 m for the G1), and the human
motion is designed through the retarget's default scale factors (root x/y 0.80, root z 0.84, limb
bones 0.80: ``wmlabel/retarget/g1_23dof.toml``) so that the *retargeted* G1 puts its pelvis on the
seat, its back on the bed and its elbow on the wall. The human is not drawn to a human-sized scene.

Physical sense: the support foot's ankle is pinned in the world (``trans`` is solved per frame so
it does not move) and the foot is kept flat until it lifts, so there is no skating and no ground
penetration; all timing is smoothstep-blended (continuous velocity), and the clip starts and ends
at rest. After retarget and smoothing the G1 rests *on* its scene and not in it (checked by
``tests/test_demo.py`` with MuJoCo's collision distances: no geom deeper than 2 cm in any box):

* sit — the pelvis sphere pressed ``SEAT_PRESS_M`` into the seat;
* lie — the G1's pelvis and torso end reclined by 90° − incline (a few degrees more where the back rest
  is otherwise out of reach: 48.75° on the 45° bed), so the back lies *along* the back rest (flat on a
  0° bed, upright against a 90° one), pressed ``BACK_PRESS_M`` into it; the pose is solved on
  the G1's own collision spheres/capsules (:func:`_lie_pose`), and the human pitches subtract the lean
  of the retarget's keypoint frames in the SMPL rest pose (:func:`_rest_recline`: pelvis → spine1 leans
  back ≈ 14°, spine3 → neck ≈ 11°, which the retarget passes on to the G1's pelvis and torso);
* lean — the body rolls about the support ankle only until the arm is at the wall face (1 cm press), and
  the wall stands where that arm ends (``LEAN_WALL_DISTANCE_M``); the roll (``LEAN_ROLL_RAD``) is sized so
  that the arm comes within the contact distance just before the CoM leaves the support foot.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from wmlabel import rotations as rot

#: the retarget's default human → G1 scale factors this design aims through (g1_23dof.toml)
ROOT_XY_SCALE = 0.80
ROOT_Z_SCALE = 0.84
LIMB_SCALE = 0.80
#: G1 geometry the design aims at (wmlabel/robots/g1/g1.xml): pelvis collision sphere below the root
G1_PELVIS_SPHERE_OFFSET_M = 0.08
G1_PELVIS_SPHERE_RADIUS_M = 0.07
#: how far (m) the design presses the G1's pelvis sphere into the seat, so the contact survives IK
#: error and smoothing (annotate counts contacts within 2 cm, penetration included)
SEAT_PRESS_M = 0.015
#: front edge of the chair and bed presets (m, robot frame): the standing G1's heels and shins are
#: clear of it (its heel is about 0.11 m behind the pelvis), as a person stands in front of a chair
SEAT_FRONT_X_M = -0.15
#: how far behind the seat's front edge (m) the seated G1's pelvis sphere ends up
SIT_DEPTH_M = 0.08

DEFAULT_FPS = 60.0
SMPL_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # SMPL axes (x left, y up, z fwd) → world (facing +x)


# ---------------------------------------------------------------------------- small math


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope at both ends (C¹): 3x² − 2x³ on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return smoothstep((t - t0) / max(t1 - t0, 1e-9))


def rot_x(a) -> np.ndarray:
    """World rotation(s) about +x (forward): negative angles tip up-vectors toward +y (left)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(a.shape + (3, 3))


def rot_y(a) -> np.ndarray:
    """World rotation(s) about +y (left): positive angles tip up-vectors forward (+x)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(a.shape + (3, 3))


def rot_z(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(a.shape + (3, 3))


# ---------------------------------------------------------------------------- the body


@dataclass
class SmplClip:
    """SMPL parameters of one clip, AMASS layout (world Z-up)."""

    clip_id: str
    fps: float
    poses: np.ndarray  # (T, 72) axis-angle: root + 23 body joints
    trans: np.ndarray  # (T, 3) m
    betas: np.ndarray = field(default_factory=lambda: np.zeros(10))
    gender: str = "neutral"
    provenance: dict = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return len(self.poses)


class _Body:
    """Neutral SMPL skeleton helpers: rest joints in world axes, local rotations from global ones."""

    def __init__(self):
        from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS, neutral_skeleton

        self.skel = neutral_skeleton()
        self.names = list(SMPL_JOINT_NAMES)
        self.parents = list(SMPL_PARENTS)
        self.J = self.skel.rest_joints_m @ SMPL_WORLD.T  # rest joints, world axes (facing +x)

    def idx(self, name: str) -> int:
        return self.names.index(name)

    def bone(self, child: str) -> np.ndarray:
        """Rest vector parent → child, world axes."""
        c = self.idx(child)
        return self.J[c] - self.J[self.parents[c]]

    def poses_from_globals(self, R_world: dict[str, np.ndarray], T: int) -> np.ndarray:
        """Global segment rotations (world ← rest-in-world-axes) → SMPL local axis-angles (T, 72).

        Joints not given inherit their parent's global rotation (local identity)."""
        G = np.empty((T, 24, 3, 3))
        for i, n in enumerate(self.names):
            if n in R_world:
                G[:, i] = np.broadcast_to(R_world[n], (T, 3, 3))
            else:
                G[:, i] = G[:, self.parents[i]] if self.parents[i] >= 0 else np.eye(3)
        # SMPL global = R_world · SMPL_WORLD (SMPL rest axes turned to face +x)
        S = G @ SMPL_WORLD
        L = np.empty_like(S)
        L[:, 0] = S[:, 0]
        for i in range(1, 24):
            L[:, i] = np.swapaxes(S[:, self.parents[i]], -1, -2) @ S[:, i]
        aa = rot.quat_to_rotvec(rot.quat_from_matrix(L.reshape(-1, 3, 3))).reshape(T, 72)
        return aa

    def fk(self, poses: np.ndarray, trans: np.ndarray) -> np.ndarray:
        from wmlabel.ingest.skeleton import smpl_fk

        pos, _ = smpl_fk(poses[:, :3], poses[:, 3:], trans, self.skel)
        return pos


def _leg_ik(hip: np.ndarray, ankle: np.ndarray, L1: float, L2: float) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal two-link IK (world x–z), knee in front: (thigh, shank) pitch angles about +y.

    A segment's pitch p rotates its rest (downward) direction by ``rot_y(p)``: negative p swings a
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


def _arm_down(side: str, abduction_rad=0.0) -> np.ndarray:
    """Upper-arm global rotation: the T-pose arm turned down along the body, then abducted."""
    sgn = 1.0 if side == "left" else -1.0
    return rot_x(-sgn * (math.pi / 2 - np.asarray(abduction_rad)))


def _pose_clip(body: _Body, clip_id: str, fps: float, R: dict[str, np.ndarray], pelvis_target: np.ndarray, anchor: Callable[[np.ndarray], np.ndarray] | None, provenance: dict) -> SmplClip:
    """Globals + pelvis target → SmplClip; with ``anchor``, trans is corrected so the anchored joints
    stay where the anchor function says (feet planted exactly)."""
    T = len(pelvis_target)
    poses = body.poses_from_globals(R, T)
    trans = pelvis_target - body.J[0]  # pelvis_world = J0 + trans (SMPL)
    if anchor is not None:
        pos = body.fk(poses, trans)
        trans = trans + anchor(pos)
    return SmplClip(clip_id=clip_id, fps=fps, poses=poses, trans=trans, provenance=provenance)


# ---------------------------------------------------------------------------- tasks


def _time(duration_s: float, fps: float) -> np.ndarray:
    return np.arange(int(round(duration_s * fps))) / fps


def _leg_chain(body: _Body, side: str, pelvis_pos: np.ndarray, R_pelvis: np.ndarray, ankle_world: np.ndarray, R: dict) -> None:
    """Fill thigh / shank / flat-foot globals of a planted leg whose ankle is at ``ankle_world``."""
    hip_rest = body.J[body.idx(f"{side}_hip")] - body.J[0]
    hip = pelvis_pos + np.einsum("tij,j->ti", R_pelvis, hip_rest)
    L1 = float(np.linalg.norm(body.bone(f"{side}_knee")[[0, 2]]))
    L2 = float(np.linalg.norm(body.bone(f"{side}_ankle")[[0, 2]]))
    # the rest bones lean slightly; correct the pitch by their rest angle
    off_t = math.atan2(body.bone(f"{side}_knee")[0], -body.bone(f"{side}_knee")[2])
    off_s = math.atan2(body.bone(f"{side}_ankle")[0], -body.bone(f"{side}_ankle")[2])
    p_thigh, p_shank = _leg_ik(hip, ankle_world, L1, L2)
    R[f"{side}_hip"] = rot_y(p_thigh + off_t)
    R[f"{side}_knee"] = rot_y(p_shank + off_s)
    R[f"{side}_ankle"] = np.broadcast_to(np.eye(3), R_pelvis.shape)  # flat foot, facing +x


def _rest_ankles(body: _Body, pelvis_xy=(0.0, 0.0)) -> dict[str, np.ndarray]:
    """Ankle positions of the rest stance with the pelvis above ``pelvis_xy`` and the floor at z = 0."""
    floor = body.J[body.idx("left_ankle"), 2] - body.skel.ankle_height_m
    out = {}
    for side in ("left", "right"):
        a = body.J[body.idx(f"{side}_ankle")] - body.J[0]
        out[side] = np.array([pelvis_xy[0] + a[0], pelvis_xy[1] + a[1], body.J[body.idx(f"{side}_ankle"), 2] - floor])
    return out


def _standing_pelvis_z(body: _Body) -> float:
    floor = body.J[body.idx("left_ankle"), 2] - body.skel.ankle_height_m
    return float(body.J[0, 2] - floor)


def _sit_down(body: _Body, t: np.ndarray, t0: float, t1: float, seat_pelvis_x_r: float, seat_pelvis_z_r: float, seated_pitch: np.ndarray | float = 0.0):
    """Shared sit-down: pelvis target (human frame) and trunk/pelvis pitch over time."""
    s = ramp(t, t0, t1)
    stand_z = _standing_pelvis_z(body) - 0.01  # knees soft
    px = s * (seat_pelvis_x_r / ROOT_XY_SCALE)
    pz = stand_z + s * (seat_pelvis_z_r / ROOT_Z_SCALE - stand_z)
    # lean forward while descending (keeps the CoM over the feet), back up once seated
    bell = np.sin(np.pi * np.clip((t - t0) / (t1 - t0 + 0.6), 0, 1)) ** 2
    trunk_pitch = 0.55 * bell
    pelvis_pitch = 0.35 * bell + np.asarray(seated_pitch) * ramp(t, t1 - 0.2, t1 + 0.6)
    return np.stack([px, np.zeros_like(px), pz], axis=1), pelvis_pitch, trunk_pitch


def _trunk(R: dict, R_pelvis: np.ndarray, trunk_pitch: np.ndarray, trunk_roll: np.ndarray | float = 0.0) -> None:
    """Spread a trunk pitch (about +y, forward positive) and roll over spine1..3, neck, head."""
    tr = np.asarray(trunk_roll) * np.ones_like(trunk_pitch)
    for k, n in enumerate(("spine1", "spine2", "spine3")):
        f = (k + 1) / 3.0
        R[n] = rot_x(tr * f) @ rot_y(trunk_pitch * f) @ R_pelvis
    R["neck"] = R["spine3"]
    R["head"] = R["spine3"]


def _arms_relaxed(R: dict, T: int, R_trunk: np.ndarray, forward_rad: np.ndarray | float = 0.15, elbow_rad: np.ndarray | float = 0.3, abduction_rad: float = 0.12) -> None:
    fwd = np.asarray(forward_rad) * np.ones(T)
    for side in ("left", "right"):
        sgn = 1.0 if side == "left" else -1.0
        upper = R_trunk @ rot_y(-fwd) @ _arm_down(side, abduction_rad)
        R[f"{side}_collar"] = R_trunk
        R[f"{side}_shoulder"] = upper
        # elbow flexion: the forearm swings forward about the upper arm's left axis
        R[f"{side}_elbow"] = upper @ _elbow_flex(side, np.asarray(elbow_rad) * np.ones(T))
        R[f"{side}_wrist"] = R[f"{side}_elbow"]


def _arms_on_belly(R: dict, R_trunk: np.ndarray, k: np.ndarray, forward_rad: np.ndarray, elbow_rad: np.ndarray) -> None:
    """Blend (k: 0 → 1) both arms from a relaxed pose (``forward_rad``, ``elbow_rad``, as
    :func:`_arms_relaxed`) into forearms folded across the belly: upper arm a little further forward,
    turned in about its own axis, elbow bent more — the hands stay on the body, off the bed."""
    for side in ("left", "right"):
        sgn = 1.0 if side == "left" else -1.0
        upper = R_trunk @ rot_y(-(forward_rad + 0.15 * k)) @ _arm_down(side, 0.12 - 0.05 * k) @ rot_y(sgn * 0.9 * k)
        R[f"{side}_shoulder"] = upper
        R[f"{side}_elbow"] = upper @ _elbow_flex(side, elbow_rad + 0.3 * k)
        R[f"{side}_wrist"] = R[f"{side}_elbow"]


def _elbow_flex(side: str, angle) -> np.ndarray:
    """Local elbow flexion in rest-in-world axes: the T-pose forearm (along ±y) turned forward (+x)."""
    sgn = 1.0 if side == "left" else -1.0
    return rot_z(-sgn * np.asarray(angle))


@dataclass(frozen=True)
class Task:
    name: str
    defaults: dict[str, Any]
    make: Callable[..., tuple[SmplClip, Any]]
    clip_name: Callable[[dict], str]

    def check_params(self, params: dict) -> dict:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"task '{self.name}' has no parameter(s) {unknown} (known: {sorted(self.defaults)})")
        p = {**self.defaults, **params}
        for k, v in p.items():
            if isinstance(self.defaults[k], (int, float)) and not isinstance(self.defaults[k], bool):
                if not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"task '{self.name}': {k} must be a number, got {v!r}")
        _RANGES.get(self.name, lambda p: None)(p)
        return p


def _check_sit(p):
    if not 0.15 <= p["seat_height_m"] <= 0.40:
        raise ValueError(f"sit: seat_height_m must be in [0.15, 0.40] m for the G1, got {p['seat_height_m']}")
    if p["duration_s"] < 4.0:
        raise ValueError("sit: duration_s must be at least 4 s")


def _check_lie(p):
    if not 0.0 <= p["incline_deg"] <= 90.0:
        raise ValueError(f"lie: incline_deg must be in [0, 90], got {p['incline_deg']}")
    if p["duration_s"] < 7.0:
        raise ValueError("lie: duration_s must be at least 7 s")


def _check_lean(p):
    if p["contact"] not in ("elbow", "shoulder"):
        raise ValueError(f"lean: contact must be 'elbow' or 'shoulder', got {p['contact']!r}")
    if not 0.0 <= p["raise_m"] <= 0.35:
        raise ValueError(f"lean: raise_m must be in [0, 0.35] m, got {p['raise_m']}")
    if p["duration_s"] < 5.0:
        raise ValueError("lean: duration_s must be at least 5 s")
    if p["wall_distance_m"] is not None and not (isinstance(p["wall_distance_m"], (int, float)) and 0.2 <= p["wall_distance_m"] <= 1.0):
        raise ValueError(f"lean: wall_distance_m must be in [0.2, 1.0] m, got {p['wall_distance_m']!r}")


_RANGES = {"sit": _check_sit, "lie": _check_lie, "lean": _check_lean}


def _provenance(task: str, params: dict) -> dict:
    from wmlabel import __version__

    return {"synthetic": True, "generator": "wmlabel.demo", "task": task, "params": params, "version": __version__}


def make_sit(seat_height_m: float = 0.25, duration_s: float = 6.0, fps: float = DEFAULT_FPS, clip_id: str | None = None):
    """Stand 1 s, sit down onto a chair of ``seat_height_m`` (robot frame) over 2.2 s, stay seated."""
    from wmlabel.scene import preset

    params = {"seat_height_m": seat_height_m, "duration_s": duration_s, "fps": fps}
    scene = preset("chair", seat_height_m=seat_height_m, front_x_m=SEAT_FRONT_X_M)
    seat = scene.box("seat")
    front_x = seat.center_m[0] + seat.half_size_m[0]
    body = _Body()
    t = _time(duration_s, fps)
    T = len(t)
    # robot pelvis on the seat: sphere centre just behind the front edge, pressed SEAT_PRESS_M in
    # well back on the seat, so that once the trunk is upright the CoM sits over the pelvis contact
    # and the feet carry little load (the load rule then frees the legs)
    sphere_x = front_x - G1_PELVIS_SPHERE_RADIUS_M - SIT_DEPTH_M
    target_x = sphere_x
    target_z = seat_height_m + G1_PELVIS_SPHERE_RADIUS_M - SEAT_PRESS_M + G1_PELVIS_SPHERE_OFFSET_M
    pelvis, p_pitch, t_pitch = _sit_down(body, t, 1.0, 3.2, target_x, target_z, seated_pitch=-0.20)
    R: dict[str, np.ndarray] = {}
    R_pelvis = rot_y(p_pitch)
    R["pelvis"] = R_pelvis
    _trunk(R, R_pelvis, t_pitch - 0.15 * ramp(t, 3.0, 3.8))
    ankles = _rest_ankles(body)
    for side in ("left", "right"):
        _leg_chain(body, side, pelvis, R_pelvis, np.broadcast_to(ankles[side], (T, 3)), R)
    # hands come forward onto the thighs as the body goes down (not onto the seat beside the pelvis)
    _arms_relaxed(R, T, R["spine3"], forward_rad=0.25 * ramp(t, 1.0, 2.0), elbow_rad=0.3 + 1.0 * ramp(t, 1.0, 2.5))
    li, ri = body.idx("left_ankle"), body.idx("right_ankle")
    target = 0.5 * (ankles["left"] + ankles["right"])
    clip = _pose_clip(body, clip_id or f"demo_sit_{int(round(seat_height_m * 100)):03d}cm", fps, R, pelvis, lambda pos: target - 0.5 * (pos[:, li] + pos[:, ri]), _provenance("sit", params))
    return clip, scene


def make_lie(incline_deg: float = 45.0, duration_s: float = 8.0, fps: float = DEFAULT_FPS, clip_id: str | None = None):
    """Sit on the bed's edge (1–3.2 s), hold, then lie back onto the back rest at ``incline_deg``.

    The G1 ends with pelvis and torso both reclined by about 90° − incline (from vertical), so its back
    lies along the back rest (flat on a 0° bed, upright against a 90° one), the pelvis sphere pressed
    into the seat and the trunk pressed ``BACK_PRESS_M`` into the back rest (:func:`_lie_pose`)."""
    from wmlabel.scene import preset

    params = {"incline_deg": incline_deg, "duration_s": duration_s, "fps": fps}
    scene = preset("bed", incline_deg=incline_deg, front_x_m=SEAT_FRONT_X_M)
    seat = scene.box("bed_seat")
    front_x = seat.center_m[0] + seat.half_size_m[0]
    hinge_x = seat.center_m[0] - seat.half_size_m[0]
    h = seat.top_height_m()
    body = _Body()
    t = _time(duration_s, fps)
    T = len(t)
    theta = math.radians(incline_deg)
    off_p = _rest_recline(body, "pelvis", "spine1")
    off_t = _rest_recline(body, "spine3", "neck")
    final, alpha = _lie_pose(theta, hinge_x, front_x, h)  # final G1 root and pelvis/torso recline
    # deep on the seat, the pelvis close to the back rest's hinge, as one sits before lying back; an
    # upright back rest that the seated trunk reaches (legs still clear of the seat's front edge) is
    # leant on from the start instead: lying back against it then slides nothing under the thighs
    upright_x = float(_lie_pose(theta, hinge_x, front_x, h, upright=True)[0][0])
    sx = hinge_x + G1_PELVIS_SPHERE_RADIUS_M + LIE_HINGE_GAP_M
    if upright_x >= front_x - LIE_MAX_SIT_DEPTH_M:
        sx = min(sx, upright_x)
    sz = h + G1_PELVIS_SPHERE_RADIUS_M - SEAT_PRESS_M
    t_sit, t_hold, t_lie0, t_lie1 = 3.2, 3.8, 4.2, 6.4
    lie = ramp(t, t_lie0, t_lie1)
    # seated upright *for the G1* (its torso follows spine3 → neck, which leans back off_t at rest):
    # a reclined seated torso would already touch an upright back rest before lying back
    sit_pelvis, p_pitch_sit, t_pitch_sit = _sit_down(body, t, 1.0, t_sit, sx, sz + G1_PELVIS_SPHERE_OFFSET_M, seated_pitch=off_t)
    # human global pitches (about +y, forward positive) blending from the seated pose into the ones
    # the retarget turns into a G1 pelvis and torso reclined by alpha (keypoint-frame offsets removed)
    p_pelvis = (1 - lie) * p_pitch_sit + lie * (off_p - alpha)
    p_spine3 = (1 - lie) * (p_pitch_sit + t_pitch_sit) + lie * (off_t - alpha)
    recline = off_p - p_pelvis  # the G1 pelvis recline per frame
    # G1 root path while lying back: the pelvis rolls on the seat (its sphere stays pressed in) and
    # slides from the seated spot to where the back meets the back rest
    up = np.array([0.0, 0.0, 1.0])
    seat_p0 = np.array([0.0, 0.0, h])
    root = np.zeros((T, 3))
    for k in range(T):
        r = np.array([sx + lie[k] * (final[0] - sx), 0.0, h])
        r[2] += -SEAT_PRESS_M - _trunk_clearance(r, recline[k], up, seat_p0, "pelvis")
        root[k] = r
    root[:, 2] += lie * (final[2] - root[-1, 2])  # a flat back rest may lift the final pose off the seat
    lie_pelvis = root / np.array([ROOT_XY_SCALE, ROOT_XY_SCALE, ROOT_Z_SCALE])
    w = ramp(t, t_hold, t_lie0)  # both paths are still here: hand over from the sit-down's
    pelvis = (1 - w)[:, None] * sit_pelvis + w[:, None] * lie_pelvis
    R: dict[str, np.ndarray] = {}
    R_pelvis = rot_y(p_pelvis)
    R["pelvis"] = R_pelvis
    _trunk(R, R_pelvis, p_spine3 - p_pelvis)
    ankles = _rest_ankles(body)
    for side in ("left", "right"):
        a = np.broadcast_to(ankles[side], (T, 3)).copy()
        _leg_chain(body, side, pelvis, R_pelvis, a, R)
    _arms_on_belly(R, R["spine3"], ramp(t, t_lie0 - 0.6, t_lie0 + 0.6), 0.25 * ramp(t, 1.0, 2.0), 0.3 + 1.0 * ramp(t, 1.0, 2.5))
    for side in ("left", "right"):
        R[f"{side}_collar"] = R["spine3"]
    li, ri = body.idx("left_ankle"), body.idx("right_ankle")
    target = 0.5 * (ankles["left"] + ankles["right"])
    clip = _pose_clip(body, clip_id or f"demo_lie_{int(round(incline_deg)):02d}deg", fps, R, pelvis, lambda pos: target - 0.5 * (pos[:, li] + pos[:, ri]), _provenance("lie", params))
    return clip, scene


#: lateral position (m) of the standing G1's left sole centre (right: mirrored)
G1_FOOT_Y_M = 0.12
#: gap (m) between the seated G1's pelvis sphere and the bed's back-rest hinge before lying back
LIE_HINGE_GAP_M = 0.06
#: deepest seated root position behind the bed's front edge (m) at which the G1's shins, feet planted,
#: still clear the edge
LIE_MAX_SIT_DEPTH_M = 0.29
#: the lying G1's root stays at least this far (m) in front of the bed's hinge when it slides back:
#: the pelvis sphere (radius G1_PELVIS_SPHERE_RADIUS_M) stays mostly over the seat
LIE_MIN_HINGE_CLEARANCE_M = 0.02
#: how far (m) the design presses the G1's back into the back rest (as SEAT_PRESS_M for the seat)
BACK_PRESS_M = 0.005


def _rest_recline(body: _Body, base: str, top: str) -> float:
    """Recline (rad, backwards positive) of the retarget's keypoint frame ``base → top`` in the SMPL rest
    pose. The retarget orients the G1's pelvis by pelvis → spine1 and its torso by spine3 → neck
    (``wmlabel/retarget/targets.py``); in the rest skeleton both lean back (≈ 14° and 11°), so an
    upright human segment gives a reclined G1 segment and the design must subtract this."""
    v = body.J[body.idx(top)] - body.J[body.idx(base)]
    return math.atan2(-v[0], v[2])


@dataclass(frozen=True)
class _Capsule:
    """A G1 collision sphere/capsule in its body's frame at the zero pose (pelvis frame for the torso)."""

    centre: np.ndarray
    axis: np.ndarray
    half_length_m: float
    radius_m: float

    def signed_distance(self, root: np.ndarray, R: np.ndarray, n: np.ndarray, p0: np.ndarray) -> float:
        """Signed distance (m) of the geom, placed by root position/rotation, from the plane (n, p0)."""
        c = root + R @ self.centre
        a = R @ self.axis
        return float(n @ (c - p0) - abs(n @ a) * self.half_length_m - self.radius_m)


_G1_TRUNK_CACHE: dict = {}


def _g1_trunk_geoms() -> dict[str, list[_Capsule]]:
    """The G1's pelvis and torso (incl. head) collision geoms in the pelvis frame, waist at zero — read
    from the robot model, so the design follows its collision shapes."""
    if not _G1_TRUNK_CACHE:
        import mujoco

        from wmlabel.robots import get_profile

        prof = get_profile("g1_23dof")
        m = prof.model
        d = mujoco.MjData(m)
        d.qpos[:] = 0.0
        d.qpos[3] = 1.0
        mujoco.mj_kinematics(m, d)
        sphere, capsule = int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        for key, bname in (("pelvis", "pelvis"), ("torso", "torso_link")):
            b = m.body(bname).id
            out = []
            for g in range(m.ngeom):
                if m.geom_bodyid[g] != b or not m.geom_contype[g] or int(m.geom_type[g]) not in (sphere, capsule):
                    continue
                xm = d.geom_xmat[g].reshape(3, 3)
                hl = float(m.geom_size[g][1]) if int(m.geom_type[g]) == capsule else 0.0
                out.append(_Capsule(d.geom_xpos[g].copy(), xm[:, 2].copy(), hl, float(m.geom_size[g][0])))
            _G1_TRUNK_CACHE[key] = out
    return _G1_TRUNK_CACHE


def _trunk_clearance(root: np.ndarray, recline: float, n: np.ndarray, p0: np.ndarray, part: str) -> float:
    """Lowest signed distance (m) of the G1's ``part`` ("pelvis" / "torso") geoms from a plane, pelvis
    and torso both reclined by ``recline`` (rad) about +y (waist pitch zero)."""
    R = rot_y(-recline)
    return min(g.signed_distance(root, R, n, p0) for g in _g1_trunk_geoms()[part])


def _lie_pose(theta: float, hinge_x: float, front_x: float, h: float, upright: bool = False) -> tuple[np.ndarray, float]:
    """Final G1 pose for lying back on a bed whose seat top is at ``h`` (from ``hinge_x`` to
    ``front_x``, robot frame) and whose back rest rises from the hinge at ``theta`` (rad):
    (root position (3,) m, recline (rad from vertical) of pelvis and torso).

    The trunk lies along the back rest (recline 90° − θ), the pelvis sphere pressed ``SEAT_PRESS_M``
    into the seat, and slides along the seat (never past ``LIE_MIN_HINGE_CLEARANCE_M`` in front of the
    hinge: it stays on the seat) until the trunk is pressed ``BACK_PRESS_M`` into the back rest. If the
    back rest is still out of reach there, the trunk reclines further until it touches; a flat back
    rest lifts the pose instead, so that nothing is deeper than the presses. ``upright``: the same slide
    for an upright trunk (recline 0, no further recline or lift): where a seated G1 meets the back rest."""
    up = np.array([0.0, 0.0, 1.0])
    seat_p0 = np.array([0.0, 0.0, h])
    n = np.array([math.sin(theta), 0.0, math.cos(theta)])
    back_p0 = np.array([hinge_x, 0.0, h])
    x_min = hinge_x + LIE_MIN_HINGE_CLEARANCE_M

    def back_gap(r, rec):
        return min(_trunk_clearance(r, rec, n, back_p0, p) for p in ("pelvis", "torso")) + BACK_PRESS_M

    def on_seat(x, rec):  # the seat fixes the height (it is horizontal: the clearance is linear in z)
        r = np.array([x, 0.0, h])
        r[2] += -SEAT_PRESS_M - _trunk_clearance(r, rec, up, seat_p0, "pelvis")
        return r

    recline = 0.0 if upright else math.pi / 2 - theta
    root = on_seat(hinge_x + G1_PELVIS_SPHERE_RADIUS_M + LIE_HINGE_GAP_M, recline)
    if theta > math.radians(5.0):
        for _ in range(8):  # slide back (or forward) until the back reaches the back rest
            root = on_seat(float(np.clip(root[0] - back_gap(root, recline) / math.sin(theta), x_min, front_x - 0.05)), recline)
        if upright:
            return root, recline
        step = math.radians(0.25)
        while back_gap(root, recline) > 1e-3 and recline < math.pi / 2:  # out of reach: recline further
            recline += step
            root = on_seat(root[0], recline)
    for _ in range(8):  # a flat back rest: lift until no deeper than BACK_PRESS_M
        gap = back_gap(root, recline)
        if gap > -1e-4 or math.cos(theta) < 0.05:
            break
        root[2] -= gap / math.cos(theta)
    return root, recline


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


def make_lean(raise_m: float = 0.2, contact: str = "elbow", wall_distance_m: float | None = None, duration_s: float = 6.5, fps: float = DEFAULT_FPS, clip_id: str | None = None):
    """Shift onto the left foot (1–2 s), lift the right foot by ``raise_m`` (robot frame, 2–3 s), lean
    left onto a wall by the elbow or the shoulder (3–4.3 s), hold."""
    from wmlabel.scene import preset

    if wall_distance_m is None:
        wall_distance_m = LEAN_WALL_DISTANCE_M[contact]
    params = {"raise_m": raise_m, "contact": contact, "wall_distance_m": wall_distance_m, "duration_s": duration_s, "fps": fps}
    scene = preset("wall", distance_m=wall_distance_m, side="left")
    body = _Body()
    t = _time(duration_s, fps)
    T = len(t)
    ankles = _rest_ankles(body)
    # the free foot lifts before the lean: rolling the body toward the wall about the support ankle
    # would otherwise raise it off the floor while still "in stance", dragging the retarget
    shift = ramp(t, 1.0, 2.0)
    lift = ramp(t, 2.0, 3.0)
    lean = ramp(t, 3.0, 4.3)
    elbow = contact == "elbow"
    gamma = LEAN_ROLL_RAD[contact] * lean  # roll toward the wall about the left ankle (rad)
    # standing pelvis, shifted over the left foot
    stand_z = _standing_pelvis_z(body) - 0.01
    left_a = ankles["left"]
    # the weight goes over the *robot's* left foot: the G1 stands wider than the human (hip bones
    # scaled 1.4), so the human pelvis shifts past its own ankle to bring the G1's CoM over its sole
    shift_y = (G1_FOOT_Y_M + 0.045) / ROOT_XY_SCALE  # + the free leg hanging on the other side
    pelvis0 = np.stack([np.zeros(T), shift * shift_y, np.full(T, stand_z)], axis=1)
    # roll everything above the left ankle by gamma about the ankle (x axis)
    Rg = rot_x(-gamma)
    rel = pelvis0 - left_a
    pelvis = left_a + np.einsum("tij,tj->ti", Rg, rel)
    R: dict[str, np.ndarray] = {}
    hip_roll = 0.06 * shift  # a little hip roll as the weight goes over the left leg
    R_pelvis = Rg @ rot_x(-hip_roll)
    R["pelvis"] = R_pelvis
    _trunk(R, R_pelvis, np.zeros(T), trunk_roll=hip_roll)
    # left (support) leg: straight-ish, from the pelvis to the pinned ankle; foot flat
    _leg_chain_3d(body, "left", pelvis, R_pelvis, np.broadcast_to(left_a, (T, 3)), R)
    la, ra = body.idx("left_ankle"), body.idx("right_ankle")
    R_base = dict(R)

    def build(a_lift: float) -> SmplClip:
        R = dict(R_base)
        # right (free) leg: follows the body, then hip and knee flex to lift the foot by raise_m
        R["right_hip"] = Rg @ rot_x(-0.5 * hip_roll) @ rot_y(-a_lift * lift)
        R["right_knee"] = R["right_hip"] @ rot_y(1.6 * a_lift * lift)
        R["right_ankle"] = R["right_knee"] @ rot_y(-0.6 * a_lift * lift)
        # arms: the right one relaxed; the left one abducted toward the wall, elbow bent (elbow lean) or
        # kept hanging with the shoulder against the wall (shoulder lean)
        R_trunk = R["spine3"]
        _arms_relaxed(R, T, R_trunk, forward_rad=0.1, elbow_rad=0.3, abduction_rad=0.12)
        if elbow:
            k = ramp(t, *LEAN_ARM_S)
            ab = 0.12 + 0.75 * k
            flex = 0.3 + 1.5 * k
            upper = R_trunk @ rot_y(-0.35 * k) @ _arm_down("left", ab)
            R["left_shoulder"] = upper
            R["left_elbow"] = upper @ _elbow_flex("left", flex)
            R["left_wrist"] = R["left_elbow"]
        else:
            # upper arm brought in front of the body and the forearm across the belly, so that the
            # shoulder (upper-arm capsule), not the elbow, is what reaches the wall
            k = ramp(t, *LEAN_ARM_S)
            # (the last factor turns the upper arm about its own axis: internal rotation, forearm inward)
            upper = R_trunk @ rot_y(-0.45 * k) @ _arm_down("left", 0.12 - 0.55 * k) @ rot_y(1.0 * k)
            R["left_shoulder"] = upper
            R["left_elbow"] = upper @ _elbow_flex("left", 0.3 + 1.3 * k)
            R["left_wrist"] = R["left_elbow"]
        name = clip_id or f"demo_lean_{contact}_{int(round(raise_m * 100)):02d}cm"
        return _pose_clip(body, name, fps, R, pelvis, lambda pos: left_a - pos[:, la], _provenance("lean", params))

    # the roll toward the wall already lifts the free foot a little: aim the knee raise so that the
    # final lift is raise_m for the robot (raise_m / LIMB_SCALE for the human)
    want = raise_m / LIMB_SCALE
    aim = want
    for _ in range(6):
        clip = build(_knee_raise_angle(body, max(aim, 0.0)))
        ends = body.fk(clip.poses[[0, -1]], clip.trans[[0, -1]])
        got = float(ends[1, ra, 2] - ends[0, ra, 2])
        if abs(got - want) < 2e-3:
            break
        aim -= got - want
    return clip, scene


def _leg_chain_3d(body: _Body, side: str, pelvis: np.ndarray, R_pelvis: np.ndarray, ankle_world: np.ndarray, R: dict) -> None:
    """A planted leg when the body is rolled: sagittal IK in the leg's own (rolled) plane, flat foot."""
    hip_rest = body.J[body.idx(f"{side}_hip")] - body.J[0]
    hip = pelvis + np.einsum("tij,j->ti", R_pelvis, hip_rest)
    d = ankle_world - hip
    roll = np.arctan2(d[:, 1], -d[:, 2])  # lateral swing of the hip→ankle line
    Rr = rot_x(roll)
    # work in the rolled plane: express the ankle relative to the hip, un-rolled
    d_local = np.einsum("tji,tj->ti", Rr, d)
    L1 = float(np.linalg.norm(body.bone(f"{side}_knee")))
    L2 = float(np.linalg.norm(body.bone(f"{side}_ankle")))
    p_thigh, p_shank = _leg_ik(np.zeros_like(d_local), d_local, L1, L2)
    R[f"{side}_hip"] = Rr @ rot_y(p_thigh)
    R[f"{side}_knee"] = Rr @ rot_y(p_shank)
    R[f"{side}_ankle"] = np.broadcast_to(np.eye(3), R_pelvis.shape)


def _knee_raise_angle(body: _Body, raise_human_m: float) -> float:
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


TASKS: dict[str, Task] = {
    "sit": Task("sit", {"seat_height_m": 0.25, "duration_s": 6.0, "fps": DEFAULT_FPS}, make_sit, lambda p: f"demo_sit_{int(round(p['seat_height_m'] * 100)):03d}cm"),
    "lie": Task("lie", {"incline_deg": 45.0, "duration_s": 8.0, "fps": DEFAULT_FPS}, make_lie, lambda p: f"demo_lie_{int(round(p['incline_deg'])):02d}deg"),
    "lean": Task("lean", {"raise_m": 0.2, "contact": "elbow", "wall_distance_m": None, "duration_s": 6.5, "fps": DEFAULT_FPS}, make_lean, lambda p: f"demo_lean_{p['contact']}_{int(round(p['raise_m'] * 100)):02d}cm"),
}

#: the demo set of ``pipelines/demo.toml``: one clip per task at the paper's middle condition
DEFAULT_CLIPS: list[dict] = [
    {"task": "sit", "seat_height_m": 0.25},
    {"task": "lie", "incline_deg": 45.0},
    {"task": "lean", "contact": "elbow", "raise_m": 0.2},
]


def generate(task: str, **params) -> tuple[SmplClip, Any]:
    """One demo clip and its robot-frame scene: ``generate("sit", seat_height_m=0.3)``."""
    if task not in TASKS:
        raise ValueError(f"unknown demo task '{task}' (known: {', '.join(TASKS)})")
    p = TASKS[task].check_params(params)
    return TASKS[task].make(**p)


# ---------------------------------------------------------------------------- files


def npz_bytes(clip: SmplClip) -> bytes:
    """The clip as an AMASS-style ``.npz``, byte-for-byte deterministic (fixed zip timestamps), so
    regenerating an unchanged demo leaves its content hash — and the pipeline's skip — intact."""
    arrays = {
        "poses": np.asarray(clip.poses, dtype=np.float64),
        "trans": np.asarray(clip.trans, dtype=np.float64),
        "betas": np.asarray(clip.betas, dtype=np.float64),
        "gender": np.array(clip.gender),
        "mocap_framerate": np.array(float(clip.fps)),
        "provenance": np.array(json.dumps(clip.provenance, sort_keys=True)),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            data = io.BytesIO()
            np.lib.format.write_array(data, arr, allow_pickle=False)
            zf.writestr(info, data.getvalue())
    return buf.getvalue()


def write_clip(clip: SmplClip, path: str | Path) -> Path:
    """Write the ``.npz`` atomically; an identical existing file is left untouched."""
    from wmlabel.dataset import atomic_write_bytes

    path = Path(path)
    data = npz_bytes(clip)
    if not (path.is_file() and path.read_bytes() == data):
        atomic_write_bytes(path, data)
    return path


def write_demo_inputs(clips: list, out_dir: str | Path) -> list[tuple[Path, Any]]:
    """Generate the demo clips (``DemoClipSpec`` or dicts with ``task``) into ``out_dir``.

    Returns (npz path, robot-frame Scene, provenance dict) per clip, in order."""
    out_dir = Path(out_dir)
    out = []
    for spec in clips:
        task, params = (spec.task, dict(spec.params)) if hasattr(spec, "task") else (spec["task"], {k: v for k, v in spec.items() if k != "task"})
        clip, scene = generate(task, **params)
        scene.source = {**scene.source, "demo": clip.clip_id}
        out.append((write_clip(clip, out_dir / f"{clip.clip_id}.npz"), scene, clip.provenance))
    return out
