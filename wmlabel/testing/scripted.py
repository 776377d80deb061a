"""Scripted robot motions for tests and benchmarks: stand, sit onto a chair, lie back onto a bed, lean on a wall.

Built from joint-angle keyframes (no human data). Poses that stand on a foot are *foot-anchored*:
per frame the root pose is solved so that the stance foot is flat on the ground at a fixed place,
which keeps the sole exactly in contact while the joints move. Every motion's metadata carries
``metadata["scripted"]`` with the scene it was made for (``Scene.to_dict()``) and the key times;
:func:`scripted_scene` rebuilds that scene.

Frames: world Z-up, metres, radians; the robot faces +x, left = +y.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from wmlabel.motion import RobotMotion
from wmlabel.robots.kinematics import pose
from wmlabel.rotations import matrix_about, quat_canonical, quat_from_matrix, quat_from_rotvec, quat_mul, quat_to_matrix

_SEAT_GEOMS = ("pelvis", "left_hip", "right_hip")  # what a seated G1 sits on (pelvis sphere, hip capsules)
_SOLE_CLEARANCE_M = 0.002  # sole bottom this far above the ground (well inside the contact distance)


class _Kin:
    """Forward kinematics of a profile's robot (no scene)."""

    def __init__(self, profile):
        self.p = profile
        self.m = profile.model
        self.d = mujoco.MjData(self.m)
        self.jidx = {n: i for i, n in enumerate(profile.joint_names)}

    def dof(self, base: np.ndarray | None = None, **angles: float) -> np.ndarray:
        q = np.array(self.p.default_pose_rad if base is None else base, dtype=np.float64)
        for k, v in angles.items():
            q[self.jidx[k]] = v
        return q

    def run(self, root_pos, root_quat, dof) -> mujoco.MjData:
        return pose(self.m, self.d, self.p.qpos_from(np.asarray(root_pos, float), np.asarray(root_quat, float), dof))

    def body(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        b = self.m.body(name).id
        return self.d.xpos[b].copy(), self.d.xmat[b].reshape(3, 3).copy()

    def geom_lowest_z(self, names) -> float:
        """Lowest surface point (z) of capsule/sphere geoms."""
        zs = []
        for n in names:
            g = self.m.geom(n).id
            c = self.d.geom_xpos[g]
            r = self.m.geom_size[g, 0]
            if int(self.m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
                ax = self.d.geom_xmat[g].reshape(3, 3)[:, 2] * self.m.geom_size[g, 1]
                zs.append(min(c[2] + ax[2], c[2] - ax[2]) - r)
            else:
                zs.append(c[2] - r)
        return float(min(zs))

    def capsule_gap(self, name: str, normal: np.ndarray, point: np.ndarray) -> float:
        """Signed distance (m) of capsule geom ``name``'s surface from the plane through ``point`` with ``normal``."""
        g = self.m.geom(name).id
        c = self.d.geom_xpos[g]
        ax = self.d.geom_xmat[g].reshape(3, 3)[:, 2] * self.m.geom_size[g, 1]
        return min(float(normal @ (c + s * ax - point)) for s in (-1, 1)) - self.m.geom_size[g, 0]

    def com(self) -> np.ndarray:
        return (self.m.body_mass @ self.d.xipos) / self.m.body_mass.sum()

    def anchored_root(
        self, dof: np.ndarray, side: str, foot_xy: tuple[float, float], foot_yaw_rad: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Root pose that puts foot ``side`` flat (sole level) at ``foot_xy`` with the sole on the ground."""
        foot = self.p.feet[side]
        self.run([0, 0, 0], [1, 0, 0, 0], dof)
        pf, Rf = self.body(foot.body)  # foot in root frame (root at identity)
        # The foot's flat orientation: the one it has in the default standing pose, yawed.
        Rflat = self._flat_foot_rotation(side)
        R_root = matrix_about("z", foot_yaw_rad) @ Rflat @ Rf.T
        quat = quat_canonical(quat_from_matrix(R_root))
        pos = np.array([foot_xy[0], foot_xy[1], 0.0]) - R_root @ pf
        self.run(pos, quat, dof)
        pos[2] += _SOLE_CLEARANCE_M - self.geom_lowest_z(foot.sole_geoms)
        # xy of the foot body origin at foot_xy
        self.run(pos, quat, dof)
        return pos, quat

    def _flat_foot_rotation(self, side: str) -> np.ndarray:
        if not hasattr(self, "_flat"):
            self._flat = {}
        if side not in self._flat:
            self.run([0, 0, self.p.default_root_height_m], [1, 0, 0, 0], self.p.default_pose_rad)
            self._flat[side] = self.body(self.p.feet[side].body)[1]
        return self._flat[side]


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _phase_weights(t: np.ndarray, phases: list[tuple[float, float]]) -> list[np.ndarray]:
    """Per phase (start_s, end_s): smoothstep progress in [0, 1] at times ``t``."""
    return [_smoothstep((t - a) / max(b - a, 1e-9)) for a, b in phases]


def _motion(profile, clip_id: str, fps: float, root_pos, root_quat, dof, scripted: dict) -> RobotMotion:
    return RobotMotion(
        clip_id=clip_id,
        fps=float(fps),
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=np.asarray(root_pos),
        root_quat_wxyz=np.asarray(root_quat),
        dof_pos_rad=np.asarray(dof),
        metadata={"source": {"file": None, "format": "scripted", "sha256": None}, "scripted": scripted},
    )


def scripted_scene(motion: RobotMotion):
    """The scene a scripted motion was made for."""
    from wmlabel.scene.model import Scene

    return Scene.from_dict(motion.metadata["scripted"]["scene"])


def _default_foot_xy(kin: _Kin, side: str) -> tuple[float, float]:
    kin.run([0, 0, kin.p.default_root_height_m], [1, 0, 0, 0], kin.p.default_pose_rad)
    p, _ = kin.body(kin.p.feet[side].body)
    return float(p[0]), float(p[1])


# --------------------------------------------------------------------------- stand


def stand_motion(profile, duration_s: float = 2.0, fps: float = 50.0, clip_id: str = "stand") -> RobotMotion:
    """The default pose held still with both soles on flat ground."""
    from wmlabel.scene.presets import flat

    kin = _Kin(profile)
    T = max(int(round(duration_s * fps)), 1)
    dof = profile.default_pose_rad.copy()
    pos, quat = kin.anchored_root(dof, "left", _default_foot_xy(kin, "left"))
    return _motion(
        profile,
        clip_id,
        fps,
        np.tile(pos, (T, 1)),
        np.tile(quat, (T, 1)),
        np.tile(dof, (T, 1)),
        {"kind": "stand", "scene": flat().to_dict()},
    )


# --------------------------------------------------------------------------- sit


def _seated_dof(kin: _Kin, knee: float, trunk_back_rad: float) -> np.ndarray:
    """Both legs: knee bent by ``knee``, shin vertical (ankle 0), trunk reclined by ``trunk_back_rad``."""
    angles = {}
    for s in ("left", "right"):
        angles[f"{s}_knee"] = knee
        angles[f"{s}_hip_pitch"] = -knee - trunk_back_rad
        angles[f"{s}_ankle_pitch"] = 0.0
    return kin.dof(**angles)


def _pelvis_bottom(kin: _Kin, dof: np.ndarray, foot_xy) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    pos, quat = kin.anchored_root(dof, "left", foot_xy)
    z = kin.geom_lowest_z(["pelvis"])
    g = kin.m.geom("pelvis").id
    return z, kin.d.geom_xpos[g].copy(), pos, quat


def _solve_seated(
    kin: _Kin, seat_height_m: float, trunk_back_rad: float, sink_m: float = 0.003
) -> tuple[np.ndarray, np.ndarray]:
    """Knee angle (bisection) at which the pelvis' lowest point is ``sink_m`` below the seat top."""
    foot_xy = _default_foot_xy(kin, "left")
    lo, hi = 0.3, 2.6
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        z, _, _, _ = _pelvis_bottom(kin, _seated_dof(kin, mid, trunk_back_rad), foot_xy)
        if z > seat_height_m - sink_m:
            lo = mid
        else:
            hi = mid
    dof = _seated_dof(kin, 0.5 * (lo + hi), trunk_back_rad)
    _, pelvis_c, _, _ = _pelvis_bottom(kin, dof, foot_xy)
    return dof, pelvis_c


def sit_motion(
    profile,
    seat_height_m: float = 0.25,
    fps: float = 50.0,
    *,
    chair_front_x_m: float = -0.05,
    pelvis_behind_edge_m: float = 0.10,
    trunk_back_rad: float = 0.10,
    clip_id: str = "sit",
) -> RobotMotion:
    """Stand 0.5 s, sit down onto a chair (preset ``chair(seat_height_m, front_x_m=chair_front_x_m)``)
    in 1.5 s with the feet fixed, stay seated 1.0 s.

    The feet are placed so that the seated pelvis is ``pelvis_behind_edge_m`` behind the seat's front
    edge: the thighs then reach over the edge instead of lying on the seat. The shins end vertical and
    the trunk reclines by ``trunk_back_rad``, so the CoM ends behind the feet, near the pelvis.
    ``metadata["scripted"]["touch_s"]`` is when the pelvis or hip geoms come within 2 cm of the seat."""
    from wmlabel.scene.presets import chair

    kin = _Kin(profile)
    seated, pelvis_c = _solve_seated(kin, seat_height_m, trunk_back_rad)
    fx, fy = _default_foot_xy(kin, "left")
    shift = (chair_front_x_m - pelvis_behind_edge_m) - pelvis_c[0]
    foot_xy = (fx + shift, fy)
    T = int(round(3.0 * fps))
    t = np.arange(T) / fps
    (w,) = _phase_weights(t, [(0.5, 2.0)])
    stand = profile.default_pose_rad
    dof = stand[None] + w[:, None] * (seated - stand)[None]
    root_pos = np.zeros((T, 3))
    root_quat = np.zeros((T, 4))
    touch = None
    for i in range(T):
        root_pos[i], root_quat[i] = kin.anchored_root(dof[i], "left", foot_xy)
        if touch is None and kin.geom_lowest_z(_SEAT_GEOMS) < seat_height_m + 0.02:
            touch = float(t[i])
    scene = chair(seat_height_m=seat_height_m, front_x_m=chair_front_x_m)
    return _motion(
        profile,
        clip_id,
        fps,
        root_pos,
        root_quat,
        dof,
        {"kind": "sit", "scene": scene.to_dict(), "touch_s": touch, "seated_s": 2.0},
    )


# --------------------------------------------------------------------------- lie


def lie_motion(
    profile,
    incline_deg: float = 45.0,
    fps: float = 50.0,
    *,
    bed_height_m: float = 0.30,
    bed_front_x_m: float = -0.05,
    clip_id: str = "lie",
) -> RobotMotion:
    """Sit down on the seat part of a bed (preset ``bed(incline_deg, height_m=bed_height_m)``) in
    1.5 s, then lie back in 1.5 s until the back rests on the raised back part, stay 0.5 s.

    The pelvis sits just in front of the hinge of the back part; lying back rotates the pelvis
    backwards on the seat and extends the waist pitch until the torso meets the back.
    ``metadata["scripted"]``: ``pelvis_touch_s`` (pelvis within 2 cm of the seat) and
    ``back_touch_s`` (torso within 2 cm of the back part)."""
    from wmlabel.scene.presets import bed

    kin = _Kin(profile)
    scene = bed(incline_deg=incline_deg, height_m=bed_height_m, front_x_m=bed_front_x_m)
    seat = scene.box("bed_seat")
    back = scene.box("bed_back")
    hinge_x = seat.center_m[0] - seat.half_size_m[0]
    seated, pelvis_c = _solve_seated(kin, bed_height_m, 0.0)
    # forearms forward over the thighs, so that only the pelvis (then the back) touches the bed
    for s_ in ("left", "right"):
        seated[kin.jidx[f"{s_}_shoulder_pitch"]] = -0.5
        seated[kin.jidx[f"{s_}_elbow"]] = 1.2
    fx, fy = _default_foot_xy(kin, "left")
    # pelvis centre one pelvis radius (+1 cm) in front of the hinge
    r_pelvis = float(kin.m.geom_size[kin.m.geom("pelvis").id, 0])
    shift = (hinge_x + r_pelvis + 0.04) - pelvis_c[0]
    foot_xy = (fx + shift, fy)
    seat_pos, seat_quat = kin.anchored_root(seated, "left", foot_xy)

    # lying back: rotate the root about the pelvis' lowest point by -gamma (about +y), extend the waist
    n_back = back.rotation_matrix()[:, 2]
    top_point = np.asarray(back.center_m) + back.rotation_matrix() @ np.array([0, 0, back.half_size_m[2]])

    def recline(frac: float):
        gamma = frac * math.radians(min(incline_deg, 60.0)) * 0.8
        waist = -frac * 0.5
        dof = seated.copy()
        dof[kin.jidx["waist_pitch"]] = waist
        for s in ("left", "right"):
            dof[kin.jidx[f"{s}_hip_pitch"]] = seated[kin.jidx[f"{s}_hip_pitch"]] - gamma  # keep thighs in place
        kin.run(seat_pos, seat_quat, dof)
        pivot = kin.d.geom_xpos[kin.m.geom("pelvis").id] - np.array([0, 0, r_pelvis])
        rq = quat_from_rotvec(np.array([0.0, -gamma, 0.0]))
        quat = quat_mul(rq, seat_quat)
        pos = pivot + quat_to_matrix(rq) @ (seat_pos - pivot)
        kin.run(pos, quat, dof)
        return pos, quat, dof, kin.capsule_gap("torso", n_back, top_point)

    hi_frac = _deepest_fraction(lambda frac: recline(frac)[3])  # the torso sinks 3 mm into the back part
    T = int(round(4.0 * fps))
    t = np.arange(T) / fps
    w_sit, w_lie = _phase_weights(t, [(0.5, 2.0), (2.0, 3.5)])
    stand = profile.default_pose_rad
    root_pos = np.zeros((T, 3))
    root_quat = np.zeros((T, 4))
    dof = np.zeros((T, profile.num_dof))
    pelvis_touch = back_touch = None
    for i in range(T):
        if t[i] < 2.0:
            dof[i] = stand + w_sit[i] * (seated - stand)
            root_pos[i], root_quat[i] = kin.anchored_root(dof[i], "left", foot_xy)
            gap = 1.0
        else:
            root_pos[i], root_quat[i], dof[i], gap = recline(w_lie[i] * hi_frac)
        if pelvis_touch is None and kin.geom_lowest_z(_SEAT_GEOMS) < bed_height_m + 0.02:
            pelvis_touch = float(t[i])
        if back_touch is None and gap < 0.02:
            back_touch = float(t[i])
    meta = {"kind": "lie", "scene": scene.to_dict(), "pelvis_touch_s": pelvis_touch, "back_touch_s": back_touch}
    return _motion(profile, clip_id, fps, root_pos, root_quat, dof, meta)


def _deepest_fraction(gap_of, press_m: float = 0.003) -> float:
    """The largest fraction in [0, 1] at which ``gap_of(fraction)`` (m, decreasing) is still above ``-press_m``,
    by bisection (1 when it is above at 1)."""
    if gap_of(1.0) > -press_m:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if gap_of(mid) > -press_m:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------- lean


def _lean_dof(kin: _Kin, side: str, frac: float, lean_rad: float, foot_raise: float) -> np.ndarray:
    """Stance leg ``side`` tilted toward the wall, the other leg raised, the wall-side arm's elbow out."""
    other = "right" if side == "left" else "left"
    sgn = 1.0 if side == "left" else -1.0
    base = kin.p.default_pose_rad
    q = base.copy()
    j = kin.jidx
    # stance leg tilts toward the wall at the ankle, the pelvis and the trunk tilt further
    q[j[f"{side}_ankle_roll"]] = base[j[f"{side}_ankle_roll"]] + sgn * frac * min(lean_rad, 0.22)
    q[j[f"{side}_hip_roll"]] = base[j[f"{side}_hip_roll"]] + sgn * frac * max(lean_rad - 0.22, 0.0)
    q[j["waist_roll"]] = -sgn * frac * 0.15
    # free leg raised: hip flexion and knee bend
    q[j[f"{other}_hip_pitch"]] = base[j[f"{other}_hip_pitch"]] - frac * foot_raise
    q[j[f"{other}_knee"]] = base[j[f"{other}_knee"]] + frac * 1.6 * foot_raise
    # wall-side arm: abducted, elbow bent so the elbow points at the wall
    q[j[f"{side}_shoulder_roll"]] = base[j[f"{side}_shoulder_roll"]] + sgn * frac * 0.9
    q[j[f"{side}_elbow"]] = base[j[f"{side}_elbow"]] + frac * 0.9
    return q


def lean_motion(
    profile,
    side: str = "left",
    foot_raise_m: float = 0.2,
    fps: float = 50.0,
    *,
    lean_rad: float = 0.34,
    clip_id: str = "lean",
) -> RobotMotion:
    """Stand 0.5 s, then in 1.5 s shift onto the ``side`` foot, raise the other foot by about
    ``foot_raise_m``, tilt toward a wall on ``side`` and put the elbow on it; hold 1.0 s.

    The wall (preset ``wall(distance_m, side)``) is placed where the elbow meets it at the end of the
    tilt, so the CoM is then beyond the stance foot toward the wall: the wall holds the robot up.
    ``metadata["scripted"]``: ``wall_distance_m``, ``touch_s`` (elbow within 2 cm of the wall)."""
    from wmlabel.scene.presets import wall

    if side not in ("left", "right"):
        raise ValueError("side must be 'left' or 'right'")
    kin = _Kin(profile)
    sgn = 1.0 if side == "left" else -1.0
    other = "right" if side == "left" else "left"
    foot_xy = _default_foot_xy(kin, side)

    def raise_height(s: float) -> float:
        dof = _lean_dof(kin, side, 1.0, lean_rad, s)
        kin.anchored_root(dof, side, foot_xy)
        return kin.geom_lowest_z(kin.p.feet[other].sole_geoms)

    lo, hi = 0.0, 1.5  # bisection on the raise parameter for the free sole's height
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if raise_height(mid) < foot_raise_m:
            lo = mid
        else:
            hi = mid
    raise_s = 0.5 * (lo + hi)
    final = _lean_dof(kin, side, 1.0, lean_rad, raise_s)
    kin.anchored_root(final, side, foot_xy)
    elbow_geom = f"{side}_elbow_yaw"
    g = kin.m.geom(elbow_geom).id
    c = kin.d.geom_xpos[g]
    ax = kin.d.geom_xmat[g].reshape(3, 3)[:, 2] * kin.m.geom_size[g, 1]
    reach = max(sgn * (c + s * ax)[1] for s in (-1, 1)) + kin.m.geom_size[g, 0]
    wall_distance = float(reach - 0.003)  # the elbow presses 3 mm into the wall
    T = int(round(3.0 * fps))
    t = np.arange(T) / fps
    (w,) = _phase_weights(t, [(0.5, 2.0)])
    root_pos = np.zeros((T, 3))
    root_quat = np.zeros((T, 4))
    dof = np.zeros((T, profile.num_dof))
    touch = None
    for i in range(T):
        dof[i] = _lean_dof(kin, side, float(w[i]), lean_rad, raise_s)
        root_pos[i], root_quat[i] = kin.anchored_root(dof[i], side, foot_xy)
        ci = kin.d.geom_xpos[g]
        axi = kin.d.geom_xmat[g].reshape(3, 3)[:, 2] * kin.m.geom_size[g, 1]
        r = max(sgn * (ci + s * axi)[1] for s in (-1, 1)) + kin.m.geom_size[g, 0]
        if touch is None and r > wall_distance - 0.02:
            touch = float(t[i])
    scene = wall(distance_m=wall_distance, side=side)
    return _motion(
        profile,
        clip_id,
        fps,
        root_pos,
        root_quat,
        dof,
        {"kind": "lean", "scene": scene.to_dict(), "wall_distance_m": wall_distance, "touch_s": touch, "side": side},
    )


def without_scene(motion: RobotMotion) -> RobotMotion:
    """The same motion, its scripted scene replaced by flat ground (e.g. the chair removed)."""
    from wmlabel.scene.presets import flat

    md = dict(motion.metadata)
    md["scripted"] = dict(md.get("scripted", {}), scene=flat().to_dict())
    return motion.replace(metadata=md)


__all__ = ["lean_motion", "lie_motion", "scripted_scene", "sit_motion", "stand_motion", "without_scene"]
