"""Scene inference: fit supporting boxes (seat, inclined back surface, wall) to where a robot motion rests.

Most human motion (AMASS and the like) comes without chair, bed or wall geometry. Supports leave a
trace in the motion itself: a non-foot body that stays still, above the ground, while the body could
not hold itself up on its feet, is resting on something. This module turns such rests into boxes:

- **seat** — a horizontal top under a resting pelvis / hips / thighs, at the lowest point of their
  collision geoms (sphere or capsule surface, not the body origin); the box stands on the ground.
- **back** — an inclined slab under a resting, reclined trunk: the plane tangent to the torso
  capsule's back side (orientation from the capsule's axis and the trunk's lateral axis).
- **wall** — a vertical slab beside a resting shoulder / elbow / hand: the plane tangent to the geom
  on the side away from the body centre.

Every box carries ``evidence`` {role, body, geoms, start_s, duration_s, residual_m, confidence, ...};
candidates below ``InferConfig.confidence_threshold`` are returned in the report and not used.
:func:`infer_scene` is pure (no files); :func:`resolve_scene` maps a ``--scene`` spec to a scene.

Frames: the robot's world frame (Z-up, metres, ground z = 0), where the robot motion lives; the
scene it returns has ``frame = "robot"``. Thresholds and their readings: ``docs/scene_inference.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from wmlabel.annotate.support import convex_hull_xy
from wmlabel.errors import InputError
from wmlabel.motion import RobotMotion
from wmlabel.scene.model import Box, Scene

INFER_SPEC = "infer"
_SAMPLES_PER_CAPSULE = 5  # points along a capsule's axis used for contact and clearance tests


@dataclass
class InferConfig:
    """Thresholds of scene inference. Lengths in metres, speeds in m/s, durations in seconds.

    Rest detection
    - ``rest_speed_threshold_m_s``: a body rests while the speed of its origin (positions smoothed
      over ``smooth_window_s``) stays below this.
    - ``min_rest_duration_s``: shortest rest that counts; ``max_rest_gap_s``: shorter gaps inside a
      rest are bridged (jitter).
    Geometry
    - ``min_height_above_ground_m``: a support surface lower than this is the ground itself.
    - ``contact_tolerance_m``: other resting geoms whose surface is this close to a fitted plane
      touch it too (they join the box's evidence and footprint).
    - ``penetration_tolerance_m``: robot geoms may sink this far into a box; deeper, at any frame
      of the clip, means the box cannot be there (the footprint is trimmed or the candidate dropped).
    - ``clearance_m``: gap kept between a trimmed box edge and the geom that trimmed it.
    - ``seat_margin_m`` / ``back_margin_m`` / ``wall_margin_m``: how far a box reaches past its
      contact points (before trimming); ``max_*_size_m`` cap the box's extent.
    - ``min_box_size_m``: a footprint narrower than this after trimming is no support (e.g. the gap
      between a standing robot's legs under its pelvis).
    - ``back_thickness_m`` / ``wall_thickness_m``: slab thickness behind the fitted plane.
    - ``min_back_tilt_deg``: a trunk must recline at least this far from vertical to be resting on a
      back surface (an upright trunk holds itself); beds steeper than 90 - this are not inferred.
    - ``wall_snap_deg``: a wall normal within this angle of the trunk's forward or lateral axis is
      snapped to it (people meet walls square to the trunk).
    Support and confidence
    - ``foot_ground_tolerance_m``: a sole geom this close to the ground stands on it.
    - ``support_margin_m``: the CoM must be at least this far outside the known support polygon
      (feet on the ground, plus supports already accepted) for a rest to *need* a support.
    - ``full_confidence_duration_s``: rests this long get the full duration score.
    - ``residual_scale_m``: fit residual at which the fit score is 0.5.
    - ``confidence_threshold``: candidates below it are reported, not used.
    Bodies (profile names; defaults are the G1's)
    - ``seat_bodies``: bodies that sit (first = anchor whose rest defines the interval);
      ``seat_contact_bodies``: bodies that may rest on a seat beside them (hands), never its height;
      ``back_bodies``: trunk bodies (first = anchor, must have a capsule); ``wall_bodies``: arm
      bodies that lean; ``centre_body``: the body centre that walls are away from.
    """

    rest_speed_threshold_m_s: float = 0.05
    min_rest_duration_s: float = 0.4
    max_rest_gap_s: float = 0.1
    smooth_window_s: float = 0.1
    min_height_above_ground_m: float = 0.08
    contact_tolerance_m: float = 0.03
    penetration_tolerance_m: float = 0.015
    clearance_m: float = 0.01
    seat_margin_m: float = 0.10
    back_margin_m: float = 0.10
    wall_margin_m: float = 0.30
    max_seat_size_m: float = 0.8
    max_back_size_m: float = 2.0
    max_wall_size_m: float = 2.0
    min_box_size_m: float = 0.10
    back_thickness_m: float = 0.08
    wall_thickness_m: float = 0.10
    min_back_tilt_deg: float = 20.0
    wall_snap_deg: float = 25.0
    foot_ground_tolerance_m: float = 0.03
    support_margin_m: float = 0.0
    full_confidence_duration_s: float = 1.0
    residual_scale_m: float = 0.02
    confidence_threshold: float = 0.5
    seat_bodies: tuple[str, ...] = ("pelvis", "left_hip_roll_link", "right_hip_roll_link", "left_hip_yaw_link", "right_hip_yaw_link")
    seat_contact_bodies: tuple[str, ...] = ("left_wrist_pitch_link", "left_wrist_yaw_link", "right_wrist_pitch_link", "right_wrist_yaw_link")
    back_bodies: tuple[str, ...] = ("torso_link",)
    wall_bodies: tuple[str, ...] = (
        "left_shoulder_yaw_link", "left_elbow_link", "left_wrist_pitch_link", "left_wrist_yaw_link",
        "right_shoulder_yaw_link", "right_elbow_link", "right_wrist_pitch_link", "right_wrist_yaw_link",
    )
    centre_body: str = "torso_link"

    def __post_init__(self) -> None:
        for name in ("seat_bodies", "seat_contact_bodies", "back_bodies", "wall_bodies"):
            setattr(self, name, tuple(getattr(self, name)))
        for f in self.__dataclass_fields__:
            v = getattr(self, f)
            if isinstance(v, float) and not (math.isfinite(v) and v >= 0):
                raise InputError(f"scene inference: {f} must be a finite number >= 0, got {v}")
        if self.rest_speed_threshold_m_s <= 0 or self.min_rest_duration_s <= 0:
            raise InputError("scene inference: rest_speed_threshold_m_s and min_rest_duration_s must be positive")
        if not 0.0 <= self.confidence_threshold <= 1.0:
            raise InputError(f"scene inference: confidence_threshold must be in [0, 1], got {self.confidence_threshold}")
        if not 0.0 <= self.min_back_tilt_deg < 90.0:
            raise InputError(f"scene inference: min_back_tilt_deg must be in [0, 90), got {self.min_back_tilt_deg}")

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("seat_bodies", "seat_contact_bodies", "back_bodies", "wall_bodies"):
            d[k] = list(d[k])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "InferConfig":
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise InputError(f"scene inference: unknown settings {unknown}")
        return cls(**d)


# ----------------------------------------------------------------------------- kinematics


@dataclass
class Kinematics:
    """Forward kinematics of a clip: per frame body origins/axes, collision geoms as swept spheres, CoM.

    Geoms are represented as sample points with a radius: a sphere is one point, a capsule
    (or cylinder) ``_SAMPLES_PER_CAPSULE`` points along its axis, a box or ellipsoid one point with
    its largest half size (conservative). ``sample_pos_m`` (T, S, 3), ``sample_radius_m`` (S,),
    ``sample_geom`` (S,) geom id; ``body_pos_m`` (T, B, 3); ``body_rot`` (T, B, 3, 3) body → world;
    ``com_m`` (T, 3). ``capsule_ends_m`` (T, G, 2, 3) geom axis end points (equal for spheres)."""

    fps: float
    body_names: list[str]
    geom_names: list[str]
    geom_body: np.ndarray
    geom_radius_m: np.ndarray
    geom_is_capsule: np.ndarray
    body_pos_m: np.ndarray
    body_rot: np.ndarray
    capsule_ends_m: np.ndarray
    sample_pos_m: np.ndarray
    sample_radius_m: np.ndarray
    sample_geom: np.ndarray
    com_m: np.ndarray
    sole_geoms: np.ndarray  # geom ids of the feet's soles

    def body_id(self, name: str) -> int:
        return self.body_names.index(name)

    def geoms_of(self, bodies) -> list[int]:
        ids = {self.body_id(b) for b in bodies if b in self.body_names}
        return [g for g in range(len(self.geom_names)) if int(self.geom_body[g]) in ids]


def forward_kinematics(motion: RobotMotion, profile) -> Kinematics:
    """``mj_kinematics`` per frame of ``motion`` on ``profile``'s robot (no scene, no dynamics)."""
    m = profile.model
    d = mujoco.MjData(m)
    qpos = np.ascontiguousarray(profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad))
    T = len(qpos)
    collide = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    G = len(collide)
    xpos = np.empty((T, m.nbody, 3))
    xmat = np.empty((T, m.nbody, 9))
    xipos = np.empty((T, m.nbody, 3))
    gpos = np.empty((T, G, 3))
    gmat = np.empty((T, G, 9))
    for t in range(T):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        xpos[t], xmat[t], xipos[t] = d.xpos, d.xmat, d.xipos
        gpos[t], gmat[t] = d.geom_xpos[collide], d.geom_xmat[collide]
    types = m.geom_type[collide]
    size = m.geom_size[collide]
    caps = np.isin(types, [int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)])
    radius = np.where(caps, size[:, 0], np.where(types == int(mujoco.mjtGeom.mjGEOM_SPHERE), size[:, 0], size.max(axis=1)))
    half = np.where(caps, size[:, 1], 0.0)
    axis = gmat.reshape(T, G, 3, 3)[..., 2] * half[None, :, None]
    ends = np.stack([gpos - axis, gpos + axis], axis=2)
    pos_list, rad_list, geom_list = [], [], []
    for i in range(G):
        n = _SAMPLES_PER_CAPSULE if caps[i] else 1
        s = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
        pos_list.append(ends[:, i, 0][:, None] + s[None, :, None] * (ends[:, i, 1] - ends[:, i, 0])[:, None])
        rad_list.append(np.full(n, radius[i]))
        geom_list.append(np.full(n, i))
    names = [m.geom(g).name for g in collide]
    mass = np.asarray(m.body_mass)
    sole = np.array([names.index(g) for g in profile.sole_geoms if g in names], dtype=np.int64)
    return Kinematics(
        fps=float(motion.fps),
        body_names=[m.body(b).name for b in range(m.nbody)],
        geom_names=names,
        geom_body=np.asarray(m.geom_bodyid[collide]),
        geom_radius_m=radius,
        geom_is_capsule=caps,
        body_pos_m=xpos,
        body_rot=xmat.reshape(T, m.nbody, 3, 3),
        capsule_ends_m=ends,
        sample_pos_m=np.concatenate(pos_list, axis=1),
        sample_radius_m=np.concatenate(rad_list),
        sample_geom=np.concatenate(geom_list),
        com_m=np.einsum("b,tbk->tk", mass, xipos) / mass.sum(),
        sole_geoms=sole,
    )


# ----------------------------------------------------------------------------- rest intervals


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True."""
    x = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    dx = np.diff(x)
    return list(zip(np.flatnonzero(dx == 1).tolist(), np.flatnonzero(dx == -1).tolist()))


def smoothed_speed(pos_m: np.ndarray, fps: float, window_s: float) -> np.ndarray:
    """(T,) speed (m/s) of a (T, 3) trajectory after a centred moving average over ``window_s``."""
    T = len(pos_m)
    if T < 2:
        return np.zeros(T)
    w = max(int(round(window_s * fps)), 1)
    if w > 1:
        k = np.ones(w) / w
        pad = np.pad(pos_m, ((w // 2, w - 1 - w // 2), (0, 0)), mode="edge")
        pos_m = np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(3)], axis=1)
    return np.linalg.norm(np.gradient(pos_m, 1.0 / fps, axis=0), axis=1)


def rest_intervals(speed_m_s: np.ndarray, fps: float, cfg: InferConfig) -> list[tuple[int, int]]:
    """Frame intervals [start, end) where ``speed_m_s`` stays below the rest threshold for at least
    ``min_rest_duration_s`` (gaps up to ``max_rest_gap_s`` bridged)."""
    rest = np.asarray(speed_m_s) < cfg.rest_speed_threshold_m_s
    gap = int(round(cfg.max_rest_gap_s * fps))
    for s, e in _runs(~rest):
        if s > 0 and e < len(rest) and e - s <= gap:
            rest[s:e] = True
    need = max(int(math.ceil(cfg.min_rest_duration_s * fps)), 2)
    return [(s, e) for s, e in _runs(rest) if e - s >= need]


def body_rest_intervals(kin: Kinematics, body: str, cfg: InferConfig) -> list[tuple[int, int]]:
    b = kin.body_id(body)
    return rest_intervals(smoothed_speed(kin.body_pos_m[:, b], kin.fps, cfg.smooth_window_s), kin.fps, cfg)


# ----------------------------------------------------------------------------- support need


def outside_offset(point_xy: np.ndarray, hull: np.ndarray) -> np.ndarray | None:
    """Vector from the nearest point of a ccw convex polygon to ``point_xy`` (zero inside);
    None for an empty polygon."""
    p = np.asarray(point_xy, dtype=np.float64)
    n = len(hull)
    if n == 0:
        return None
    if n == 1:
        return p - hull[0]
    a, b = hull, np.roll(hull, -1, axis=0)
    if n >= 3:
        e = b - a
        w = p - a
        if np.all(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] >= 0):
            return np.zeros(2)
    if n == 2:
        a, b = hull[:1], hull[1:]
    e = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-18), 0, 1)
    near = a + t[:, None] * e
    k = int(np.argmin(np.linalg.norm(p - near, axis=1)))
    return p - near[k]


def _feet_hull(kin: Kinematics, t: int, tol_m: float) -> np.ndarray:
    """Convex hull (ccw) of the sole points on the ground in frame ``t`` (cached per frame)."""
    cache = kin.__dict__.setdefault("_feet_hull", {})
    key = (t, tol_m)
    if key not in cache:
        sole = np.isin(kin.sample_geom, kin.sole_geoms)
        p = kin.sample_pos_m[t, sole]
        low = p[:, 2] - kin.sample_radius_m[sole] < tol_m
        cache[key] = convex_hull_xy(p[low, :2])
    return cache[key]


def support_need(kin: Kinematics, frames: np.ndarray, extra_support_xy: np.ndarray, cfg: InferConfig, toward: np.ndarray | None = None) -> float:
    """Fraction of ``frames`` in which the CoM's ground projection is more than ``support_margin_m``
    outside the convex hull of the soles on the ground plus ``extra_support_xy`` (contact points of
    supports already accepted): the body could not stand there unaided.

    ``toward`` (a horizontal unit vector): count only frames in which the CoM falls out of the
    polygon on that side (a wall pushes, it cannot pull: it can only hold a body falling toward it).
    With nothing on the ground at all, every frame needs support."""
    extra = np.asarray(extra_support_xy, dtype=np.float64).reshape(-1, 2)
    extra = convex_hull_xy(extra) if len(extra) > 2 else extra
    out = 0
    for t in frames:
        feet = _feet_hull(kin, int(t), cfg.foot_ground_tolerance_m)
        off = outside_offset(kin.com_m[t, :2], convex_hull_xy(np.concatenate([feet, extra])) if len(extra) else feet)
        if off is None:
            out += 1
            continue
        dist = float(np.linalg.norm(off))
        if dist > cfg.support_margin_m and (toward is None or float(off @ toward[:2]) > 0.5 * dist):
            out += 1
    return out / max(len(frames), 1)


# ----------------------------------------------------------------------------- box fitting


@dataclass
class _Plane:
    """A support plane: ``origin`` on it, ``normal`` pointing out of the support into the body,
    in-plane axes ``a``, ``b`` with (a, b, normal) right-handed; the box lies below the plane."""

    origin: np.ndarray
    normal: np.ndarray
    a: np.ndarray
    b: np.ndarray
    thickness_m: float

    def local(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) world points → (..., 3) (along a, along b, height above the plane)."""
        q = p - self.origin
        return np.stack([q @ self.a, q @ self.b, q @ self.normal], axis=-1)


def _fit_rect(plane: _Plane, core_ab: np.ndarray, kin: Kinematics, exclude_samples: np.ndarray, margin_m: float, max_size_m: float, cfg: InferConfig, reach_a0: float | None = None, protect: np.ndarray | None = None) -> tuple[np.ndarray | None, int, str, np.ndarray]:
    """Footprint [a0, a1, b0, b1] of a box under ``plane``: the contact points ``core_ab`` plus
    ``margin_m``, trimmed so that no robot geom of any frame sinks more than the penetration
    tolerance into the box.

    A contact point over which some other geom passes through the box's volume (a thigh's end
    above the shin that hangs down in front of a seat) is dropped from the contact points, except
    the ``protect``-ed ones (the points that define the plane). Returns (rect or None, frames with a
    conflict at a protected point, reason, mask of the kept contact points)."""
    loc = plane.local(kin.sample_pos_m)  # (T, S, 3)
    r = kin.sample_radius_m[None, :] + np.zeros(loc.shape[:2])
    sinks = (loc[..., 2] - r < -cfg.penetration_tolerance_m) & (loc[..., 2] + r > -plane.thickness_m)
    sinks[:, exclude_samples] = False
    t_idx, s_idx = np.nonzero(sinks)
    pa, pb, pr = loc[t_idx, s_idx, 0], loc[t_idx, s_idx, 1], r[t_idx, s_idx] + cfg.clearance_m
    # which contact points does a sinking geom pass over (frame count per point)?
    cover = (np.abs(pa[None] - core_ab[:, :1]) < pr[None]) & (np.abs(pb[None] - core_ab[:, 1:2]) < pr[None])  # (M, N)
    frames_over = np.array([len(np.unique(t_idx[c])) for c in cover]) if len(pa) else np.zeros(len(core_ab), dtype=int)
    tolerated = max(1, int(0.02 * kin.sample_pos_m.shape[0]))
    protected = np.zeros(len(core_ab), dtype=bool)
    if protect is not None:
        protected[protect] = True
    keep = protected | (frames_over <= tolerated)
    if not keep.any():
        keep[int(np.argmin(frames_over))] = True
    core_conflict_frames = int(len(np.unique(t_idx[np.any(cover[keep], axis=0)]))) if len(pa) else 0
    core = core_ab[keep]
    lo = core.min(axis=0)
    hi = core.max(axis=0)
    centre = 0.5 * (lo + hi)
    half_cap = 0.5 * max_size_m
    rect = np.array([max(lo[0] - margin_m, centre[0] - half_cap), min(hi[0] + margin_m, centre[0] + half_cap), max(lo[1] - margin_m, centre[1] - half_cap), min(hi[1] + margin_m, centre[1] + half_cap)])
    if reach_a0 is not None:
        rect[0] = min(rect[0], reach_a0)
    # conflicts that overlap the kept contact points cannot be trimmed away
    in_core = (pa + pr > lo[0]) & (pa - pr < hi[0]) & (pb + pr > lo[1]) & (pb - pr < hi[1])
    pa, pb, pr = pa[~in_core], pb[~in_core], pr[~in_core]
    for _ in range(64):
        hit = (pa + pr > rect[0]) & (pa - pr < rect[1]) & (pb + pr > rect[2]) & (pb - pr < rect[3])
        if not hit.any():
            break
        # trim the edge that clears this offender at the least loss of area
        i = int(np.flatnonzero(hit)[0])
        options = []
        w, h = rect[1] - rect[0], rect[3] - rect[2]
        if pa[i] - pr[i] >= hi[0]:
            options.append(((rect[1] - (pa[i] - pr[i])) * h, 1, pa[i] - pr[i]))
        if pa[i] + pr[i] <= lo[0]:
            options.append((((pa[i] + pr[i]) - rect[0]) * h, 0, pa[i] + pr[i]))
        if pb[i] - pr[i] >= hi[1]:
            options.append(((rect[3] - (pb[i] - pr[i])) * w, 3, pb[i] - pr[i]))
        if pb[i] + pr[i] <= lo[1]:
            options.append((((pb[i] + pr[i]) - rect[2]) * w, 2, pb[i] + pr[i]))
        if not options:  # overlaps the core's bounding box only diagonally: drop it
            pa, pb, pr = np.delete(pa, i), np.delete(pb, i), np.delete(pr, i)
            continue
        _, edge, value = min(options)
        rect[edge] = value
    if min(rect[1] - rect[0], rect[3] - rect[2]) < cfg.min_box_size_m:
        return None, core_conflict_frames, f"footprint narrower than min_box_size_m ({cfg.min_box_size_m} m) after clearing the body", keep
    return rect, core_conflict_frames, "", keep


def _box_from(plane: _Plane, rect: np.ndarray, name: str, evidence: dict) -> Box:
    a0, a1, b0, b1 = rect
    centre = plane.origin + plane.a * (a0 + a1) / 2 + plane.b * (b0 + b1) / 2 - plane.normal * plane.thickness_m / 2
    R = np.stack([plane.a, plane.b, plane.normal], axis=1)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    half = [(a1 - a0) / 2, (b1 - b0) / 2, plane.thickness_m / 2]
    return Box(name=name, center_m=centre.tolist(), half_size_m=half, quat_wxyz=q.tolist(), kind="inferred", evidence=evidence)


def _horizontal(v: np.ndarray) -> np.ndarray:
    h = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(h)
    return h / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _confidence(need: float, duration_s: float, residual_m: float, core_conflict_frames: int, rest_frames: int, cfg: InferConfig) -> dict:
    """Confidence in [0, 1]: product of the need for support (fraction of rest frames the body could
    not stand unaided), the duration score, the fit score and the clearance score."""
    dur = min(1.0, duration_s / max(cfg.full_confidence_duration_s, 1e-9))
    fit = 1.0 / (1.0 + (residual_m / max(cfg.residual_scale_m, 1e-9)) ** 2)
    clear = max(0.0, 1.0 - core_conflict_frames / max(0.05 * rest_frames, 1.0))
    return {"need": round(need, 4), "duration": round(dur, 4), "fit": round(fit, 4), "clearance": round(clear, 4), "confidence": round(need * dur * fit * clear, 4)}


@dataclass
class Candidate:
    role: str
    evidence: dict
    box: Box | None = None
    contact_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    reason: str = ""

    @property
    def confidence(self) -> float:
        return float(self.evidence.get("confidence", 0.0))

    def report(self, accepted: bool) -> dict:
        out = {"role": self.role, "accepted": accepted, **self.evidence}
        if self.box is not None:
            out["box"] = asdict(self.box)
        if self.reason:
            out["reason"] = self.reason
        return out


def _evidence(role: str, kin: Kinematics, body: str, geoms: list[int], s: int, e: int) -> dict:
    return {"role": role, "body": body, "geoms": [kin.geom_names[g] for g in geoms], "start_s": round(s / kin.fps, 4), "duration_s": round((e - s) / kin.fps, 4)}


def _resting_geoms(kin: Kinematics, bodies, s: int, e: int, cfg: InferConfig) -> list[int]:
    """Geoms of ``bodies`` whose body rests (origin speed below threshold) in most of [s, e)."""
    out = []
    for b in bodies:
        if b not in kin.body_names:
            continue
        sp = smoothed_speed(kin.body_pos_m[:, kin.body_id(b)], kin.fps, cfg.smooth_window_s)[s:e]
        if np.mean(sp < cfg.rest_speed_threshold_m_s) >= 0.8:
            out += kin.geoms_of([b])
    return out


def fit_seat(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A horizontal seat under the seat bodies resting in frames [s, e).

    Top height = the lowest surface point (median over the rest) of the resting seat geoms (sphere
    or capsule surface, not body origins); seat geoms and resting hands (``seat_contact_bodies``)
    within ``contact_tolerance_m`` above it are in contact and span the footprint; the box stands
    on the ground, oriented with the pelvis' heading. When the lowest points cannot carry a seat
    (another geom passes below them: a thigh's end over the shin hanging in front of the seat),
    they are dropped and the next lowest set the height (up to three tries)."""
    anchor = cfg.seat_bodies[0]
    geoms = _resting_geoms(kin, cfg.seat_bodies, s, e, cfg)
    ev = _evidence("seat", kin, anchor, geoms, s, e)
    if not geoms:
        return Candidate("seat", {**ev, "confidence": 0.0}, reason="no seat geoms rest")
    all_smp = np.flatnonzero(np.isin(kin.sample_geom, geoms))
    all_low = kin.sample_pos_m[s:e, all_smp, 2] - kin.sample_radius_m[all_smp]  # (F, n) lowest point of each sample sphere
    usable = np.ones(len(all_smp), dtype=bool)
    hands = [g for g in _resting_geoms(kin, cfg.seat_contact_bodies, s, e, cfg) if g not in geoms]
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg)
    if need < cfg.confidence_threshold:  # confidence <= need: no fit can pass (saves the fit's time)
        return Candidate("seat", {**ev, "need": round(need, 4), "confidence": round(need, 4)}, reason=f"no support needed: the CoM is over the feet in {100 * (1 - need):.0f}% of the rest")
    heading = _horizontal(np.median(kin.body_rot[s:e, kin.body_id(anchor)][:, :, 0], axis=0))
    best = None
    for _attempt in range(3):
        smp, low = all_smp[usable], all_low[:, usable]
        low_med = np.median(low, axis=0)
        h = float(low_med.min())
        if h < cfg.min_height_above_ground_m:
            return Candidate("seat", {**ev, "height_m": round(h, 4), "confidence": 0.0}, reason=f"rests on the ground (lowest point {h:.3f} m < min_height_above_ground_m)")
        n_seat = len(smp)
        if hands:  # hands resting beside the hips at seat level touch the seat too
            xs = np.flatnonzero(np.isin(kin.sample_geom, hands))
            xl = np.median(kin.sample_pos_m[s:e, xs, 2] - kin.sample_radius_m[xs], axis=0)
            near = (xl >= h - cfg.penetration_tolerance_m) & (xl <= h + cfg.contact_tolerance_m)
            smp = np.concatenate([smp, xs[near]])
            low_med = np.concatenate([low_med, xl[near]])
        touching = low_med <= h + cfg.contact_tolerance_m
        is_seat_body = np.arange(len(smp)) < n_seat
        plane = _Plane(origin=np.array([0.0, 0.0, h]), normal=np.array([0.0, 0.0, 1.0]), a=heading, b=np.cross([0.0, 0.0, 1.0], heading), thickness_m=h)
        t_smp = smp[touching]
        core = np.median(kin.sample_pos_m[s:e, t_smp], axis=0)
        lowest = np.flatnonzero((low_med[touching] <= h + 0.005) & is_seat_body[touching])  # the points that set the height
        # residual: how far the per-frame support height strays from the fitted (fixed) top
        residual = float(np.sqrt(np.mean((low.min(axis=1) - h) ** 2)))
        rect, conflicts, why, kept = _fit_rect(plane, plane.local(core)[:, :2], kin, t_smp, cfg.seat_margin_m, cfg.max_seat_size_m, cfg, protect=lowest)
        best = (h, plane, t_smp, core, residual, rect, conflicts, why, kept)
        if conflicts <= max(1, int(0.02 * (e - s))):
            break
        drop = np.isin(all_smp, t_smp[lowest])
        if drop.all() or not (usable & ~drop).any():
            break
        usable &= ~drop
    h, plane, t_smp, core, residual, rect, conflicts, why, kept = best
    score = _confidence(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in t_smp[kept]}), height_m=round(h, 4), residual_m=round(residual, 4), conflict_frames=conflicts, **score)
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("seat", ev, reason=why)
    box = _box_from(plane, rect, "seat", ev)
    return Candidate("seat", ev, box=box, contact_xy=core[kept, :2])


def _lower_tangent(xy: np.ndarray, r: np.ndarray, max_turn_deg: float = 45.0, step_deg: float = 0.25) -> tuple[float, float]:
    """The 2-D supporting line under circles (centres ``xy`` (n, 2), radii ``r``) whose normal is
    nearest the +y axis among the lines that touch two circles (an edge of the circles' hull: a
    body lying on a plane rests on at least two points). Returns (turn angle rad of the normal from
    +y toward +x, offset along the normal); one touching circle only → angle 0."""
    ang = np.radians(np.arange(-max_turn_deg, max_turn_deg + step_deg / 2, step_deg))
    nrm = np.stack([np.sin(ang), np.cos(ang)], axis=1)  # (A, 2)
    support = xy @ nrm.T - r[:, None]  # (n, A)
    who = np.argmin(support, axis=0)
    switch = np.flatnonzero(who[1:] != who[:-1])
    if len(switch) == 0:
        i = int(np.argmin(np.abs(ang)))
    else:
        i = int(switch[np.argmin(np.abs(ang[switch]))])
    return float(ang[i]), float(support[who[i], i])


def fit_back(kin: Kinematics, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """An inclined slab under the reclined trunk resting in frames [s, e).

    In the trunk's sagittal plane (spanned by the torso capsule's axis and the chest axis), the
    plane is the supporting line of the trunk geoms (capsule end spheres, head) from the back side
    that rests on two of them, nearest the chest direction: a torso lying flat gives the capsule's
    tangent plane; a head that sticks out backwards tilts it. The lateral axis is the trunk's.
    Incline = angle of the plane's normal from vertical (0° flat bed, 90° vertical back)."""
    anchor = cfg.back_bodies[0]
    b = kin.body_id(anchor)
    geoms = list(kin.geoms_of(cfg.back_bodies))
    caps = [g for g in geoms if kin.geom_is_capsule[g]]
    ev = _evidence("back", kin, anchor, geoms, s, e)
    if not caps:
        return Candidate("back", {**ev, "confidence": 0.0}, reason=f"body '{anchor}' has no capsule geom to fit a back to")
    g0 = caps[0]
    ends = kin.capsule_ends_m[s:e, g0]  # (F, 2, 3)
    u = _unit(np.median(ends[:, 1] - ends[:, 0], axis=0))
    if u[2] < 0:
        u = -u
    R = np.median(kin.body_rot[s:e, b], axis=0)
    chest = R[:, 0]
    n0 = _unit(chest - (chest @ u) * u)
    lateral = _unit(np.cross(n0, u))
    # circles of the trunk geoms in the sagittal plane, in (along u, along n0) coordinates
    smp = np.flatnonzero(np.isin(kin.sample_geom, geoms))
    med = np.median(kin.sample_pos_m[s:e, smp], axis=0)  # (n, 3)
    rad = kin.sample_radius_m[smp]
    xy = np.stack([med @ u, med @ n0], axis=1)
    phi, _ = _lower_tangent(xy, rad)
    n = _unit(math.cos(phi) * n0 + math.sin(phi) * u)
    a = _unit(np.cross(lateral, n))  # in-plane, up the slope (≈ u)
    if a @ u < 0:
        a = -a
    lateral = np.cross(n, a)
    incline_deg = math.degrees(math.acos(float(np.clip(n[2], -1, 1))))
    recline_deg = 90.0 - incline_deg
    ev.update(incline_deg=round(incline_deg, 2), recline_deg=round(recline_deg, 2))
    depth = kin.sample_pos_m[s:e, smp] @ n - rad  # (F, n) back-side offset along n
    d_frames = depth.min(axis=1)
    d = float(np.median(d_frames))
    residual = float(np.sqrt(np.mean((d_frames - d) ** 2)))
    touching = np.median(depth, axis=0) <= d + cfg.contact_tolerance_m
    plane = _Plane(origin=n * d, normal=n, a=a, b=lateral, thickness_m=cfg.back_thickness_m)
    contact = med[touching] - n[None] * rad[touching, None]
    ev.update(geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in smp[touching]}), residual_m=round(residual, 4))
    if recline_deg < cfg.min_back_tilt_deg:
        return Candidate("back", {**ev, "confidence": 0.0}, reason=f"trunk reclines {recline_deg:.1f}° < min_back_tilt_deg ({cfg.min_back_tilt_deg}°): it holds itself")
    if contact[:, 2].min() < cfg.min_height_above_ground_m:
        return Candidate("back", {**ev, "confidence": 0.0}, reason="the back rests on the ground")
    core_ab = plane.local(contact)[:, :2]
    # the slab must be wide enough for the shoulders: widen the core laterally by the trunk's radius
    r0 = float(kin.geom_radius_m[g0])
    core_ab = np.concatenate([core_ab, core_ab + [0.0, r0], core_ab - [0.0, r0]])
    on_plane = np.concatenate([np.median(depth[:, touching], axis=0) <= d + 0.005] * 3)
    # a back surface pushes along n: it holds a body whose CoM falls out of the support (feet plus
    # seats already found) backwards, against n's horizontal part
    nh = np.array([n[0], n[1], 0.0])
    toward = -nh / np.linalg.norm(nh) if np.linalg.norm(nh) > 0.3 else None
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg, toward=toward)
    if need < cfg.confidence_threshold:
        return Candidate("back", {**ev, "need": round(need, 4), "confidence": round(need, 4)}, reason=f"no support needed: the feet and seats hold the CoM in {100 * (1 - need):.0f}% of the rest")
    rect, conflicts, why, kept = _fit_rect(plane, core_ab, kin, smp[touching], cfg.back_margin_m, cfg.max_back_size_m, cfg, protect=np.flatnonzero(on_plane))
    contact = contact[kept[: len(contact)]]
    score = _confidence(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(conflict_frames=conflicts, **score)
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("back", ev, reason=why)
    box = _box_from(plane, rect, "back", ev)
    return Candidate("back", ev, box=box, contact_xy=contact[:, :2])


def fit_wall(kin: Kinematics, body: str, s: int, e: int, extra_support_xy: np.ndarray, cfg: InferConfig) -> Candidate:
    """A vertical slab beside ``body`` (an arm body) resting in frames [s, e).

    The wall's normal is horizontal, from the geom toward the body centre (``centre_body``),
    snapped to the trunk's forward/lateral axis within ``wall_snap_deg``; the plane is tangent to
    the geom's far side. Other resting arm geoms of the same side within ``contact_tolerance_m``
    of the plane touch it too."""
    side = body.split("_")[0] if body.split("_")[0] in ("left", "right") else ""
    same_side = [x for x in cfg.wall_bodies if not side or x.startswith(side + "_")]
    anchor_geoms = kin.geoms_of([body])
    ev = _evidence("wall", kin, body, anchor_geoms, s, e)
    if not anchor_geoms:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason=f"body '{body}' has no collision geom")
    c = kin.body_id(cfg.centre_body)
    a_smp = np.flatnonzero(np.isin(kin.sample_geom, anchor_geoms))
    geom_c = np.median(kin.sample_pos_m[s:e, a_smp].mean(axis=1), axis=0)
    centre = np.median(kin.body_pos_m[s:e, c], axis=0)
    away = geom_c - centre
    away[2] = 0.0
    if np.linalg.norm(away) < 0.05:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason="geom is not beside the body centre")
    v = _unit(away)  # into the wall
    Rc = np.median(kin.body_rot[s:e, c], axis=0)
    best = None
    for ax in (Rc[:, 0], Rc[:, 1]):
        h = _horizontal(ax)
        for sgn in (1.0, -1.0):
            ang = math.degrees(math.acos(float(np.clip(v @ (sgn * h), -1, 1))))
            if ang <= cfg.wall_snap_deg and (best is None or ang < best[0]):
                best = (ang, sgn * h)
    if best is not None:
        v = best[1]
    resting = _resting_geoms(kin, same_side, s, e, cfg)
    smp = np.flatnonzero(np.isin(kin.sample_geom, sorted(set(resting) | set(anchor_geoms))))
    reach = kin.sample_pos_m[s:e, smp] @ v + kin.sample_radius_m[smp]  # (F, n)
    # the outermost resting arm geom touches the wall (whichever body's rest found the candidate)
    d_frames = reach.max(axis=1)
    d = float(np.median(d_frames))
    residual = float(np.sqrt(np.mean((d_frames - d) ** 2)))
    touching = np.median(reach, axis=0) >= d - cfg.contact_tolerance_m
    outer = int(kin.sample_geom[smp[int(np.argmax(np.median(reach, axis=0)))]])
    ev["body"] = kin.body_names[int(kin.geom_body[outer])]
    n = -v
    z = np.array([0.0, 0.0, 1.0])
    plane = _Plane(origin=v * d, normal=n, a=z, b=np.cross(n, z), thickness_m=cfg.wall_thickness_m)
    contact = np.median(kin.sample_pos_m[s:e, smp[touching]], axis=0) + v[None] * kin.sample_radius_m[smp[touching], None]
    height = float(contact[:, 2].min())
    ev.update(normal=[round(x, 4) for x in n.tolist()], distance_m=round(d, 4))
    if height < cfg.min_height_above_ground_m:
        return Candidate("wall", {**ev, "confidence": 0.0}, reason="contact is at the ground")
    core_ab = plane.local(contact)[:, :2]
    # a wall stands on the ground (local a = height above it) unless the body is in the way
    need = support_need(kin, np.arange(s, e), extra_support_xy, cfg, toward=v)
    if need < cfg.confidence_threshold:
        return Candidate("wall", {**ev, "need": round(need, 4), "confidence": round(need, 4)}, reason=f"no support needed: the body does not fall toward this side in {100 * (1 - need):.0f}% of the rest")
    on_plane = np.flatnonzero(np.median(reach[:, touching], axis=0) >= d - 0.005)
    rect, conflicts, why, kept = _fit_rect(plane, core_ab, kin, smp[touching], cfg.wall_margin_m, cfg.max_wall_size_m, cfg, reach_a0=0.0, protect=on_plane)
    contact = contact[kept]
    score = _confidence(need, (e - s) / kin.fps, residual, conflicts, e - s, cfg)
    ev.update(geoms=sorted({kin.geom_names[kin.sample_geom[i]] for i in smp[touching]}), residual_m=round(residual, 4), conflict_frames=conflicts, **score)
    if rect is None:
        ev["confidence"] = 0.0
        return Candidate("wall", ev, reason=why)
    box = _box_from(plane, rect, "wall", ev)
    return Candidate("wall", ev, box=box, contact_xy=contact[:, :2])


# ----------------------------------------------------------------------------- the scene


def _overlap(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Overlap of two frame intervals, as a fraction of the shorter one."""
    inter = min(a[1], b[1]) - max(a[0], b[0])
    return max(inter, 0) / max(min(a[1] - a[0], b[1] - b[0]), 1)


def _same_box(x: Box, y: Box, tol_m: float) -> bool:
    """Two inferred boxes describe the same support: same orientation (within ~8°) and top planes
    within ``tol_m`` where they overlap."""
    Rx, Ry = x.rotation_matrix(), y.rotation_matrix()
    if Rx[:, 2] @ Ry[:, 2] < math.cos(math.radians(8.0)):
        return False
    top_x = np.asarray(x.center_m) + Rx[:, 2] * x.half_size_m[2]
    top_y = np.asarray(y.center_m) + Ry[:, 2] * y.half_size_m[2]
    if abs((top_y - top_x) @ Rx[:, 2]) > tol_m:
        return False
    return float(np.linalg.norm((top_y - top_x) - ((top_y - top_x) @ Rx[:, 2]) * Rx[:, 2])) < max(x.half_size_m[:2]) + max(y.half_size_m[:2])


def infer_scene(motion: RobotMotion, profile, config: InferConfig | None = None) -> tuple[Scene, list[dict]]:
    """Infer the supports of ``motion`` (a clip of ``profile``): the scene (ground plus the accepted
    boxes, robot frame) and a report, one dict per candidate (accepted or not) with its evidence.

    Order matters: seats are fitted first (support need judged against the feet alone), then backs,
    then walls (need judged against feet plus the accepted seats' and backs' contact points), so a
    sitting robot's resting hand does not make a wall."""
    cfg = config or InferConfig()
    if motion.robot != profile.name or list(motion.joint_names) != list(profile.joint_names):
        raise InputError(f"clip '{motion.clip_id}' is for robot '{motion.robot}', not '{profile.name}'")
    if motion.num_frames < 2:
        raise InputError(f"clip '{motion.clip_id}' has fewer than 2 frames: nothing to infer from")
    for name in ("root_pos_m", "root_quat_wxyz", "dof_pos_rad"):
        if not np.all(np.isfinite(getattr(motion, name))):
            raise InputError(f"clip '{motion.clip_id}': {name} has non-finite values")
    missing = [b for b in (cfg.seat_bodies[:1] + cfg.back_bodies[:1] + (cfg.centre_body,)) if b not in profile.body_names]
    if missing:
        raise InputError(f"scene inference: robot '{profile.name}' has no bodies {missing} (set seat_bodies / back_bodies / centre_body)")
    kin = forward_kinematics(motion, profile)
    accepted: list[Candidate] = []
    report: list[dict] = []

    def support_xy() -> np.ndarray:
        return np.concatenate([c.contact_xy for c in accepted]) if accepted else np.zeros((0, 2))

    def consider(cand: Candidate) -> None:
        ok = cand.box is not None and cand.confidence >= cfg.confidence_threshold
        if ok:
            for prev in accepted:
                if prev.role == cand.role and _same_box(prev.box, cand.box, cfg.contact_tolerance_m):
                    ok = False
                    cand.reason = f"same support as '{prev.box.name}'"
                    break
        if ok:
            base = cand.role if cand.role != "wall" else f"wall_{cand.evidence['body'].split('_')[0]}"
            names = {c.box.name for c in accepted}
            name, k = base, 2
            while name in names:
                name, k = f"{base}_{k}", k + 1
            cand.box.name = name
            cand.evidence["name"] = name
            accepted.append(cand)
        elif not cand.reason:
            cand.reason = f"confidence {cand.confidence:.2f} < confidence_threshold {cfg.confidence_threshold}"
        report.append(cand.report(ok))

    for s, e in body_rest_intervals(kin, cfg.seat_bodies[0], cfg):
        consider(fit_seat(kin, s, e, np.zeros((0, 2)), cfg))
    for s, e in body_rest_intervals(kin, cfg.back_bodies[0], cfg):
        consider(fit_back(kin, s, e, support_xy(), cfg))
    wall_intervals: list[tuple[str, tuple[int, int]]] = []
    for body in cfg.wall_bodies:
        if body not in kin.body_names:
            continue
        side = body.split("_")[0]
        for iv in body_rest_intervals(kin, body, cfg):
            # an arm resting as one piece gives one wall, found from its first (most proximal) body
            if any(sd == side and _overlap(iv, other) > 0.5 for sd, other in wall_intervals):
                continue
            wall_intervals.append((side, iv))
            consider(fit_wall(kin, body, iv[0], iv[1], support_xy(), cfg))

    boxes = [c.box for c in accepted]
    rejected = [r for r in report if not r["accepted"]]
    scene = Scene(
        name=f"inferred:{motion.clip_id}",
        boxes=boxes,
        frame="robot",
        source={"method": INFER_SPEC, "clip_id": motion.clip_id, "params": cfg.to_dict(), "rejected": [_brief(r) for r in rejected]},
    )
    return scene, report


def _brief(r: dict) -> dict:
    """A rejected candidate as kept in ``Scene.source`` (and thus in labels metadata)."""
    keep = ("role", "body", "start_s", "duration_s", "residual_m", "confidence", "reason")
    return {k: r[k] for k in keep if k in r}


def resolve_scene(spec, motion: RobotMotion, profile, config: InferConfig | None = None) -> tuple[Scene, list[dict] | None]:
    """A ``--scene`` spec for one clip: ``"infer"`` → :func:`infer_scene` (scene, report); a
    :class:`Scene` → itself; anything else → ``wmlabel.scene.io.load_scene(spec)`` (report None)."""
    if isinstance(spec, Scene):
        return spec, None
    if isinstance(spec, str) and spec.strip().lower() == INFER_SPEC:
        return infer_scene(motion, profile, config)
    from wmlabel.scene.io import load_scene

    return load_scene(spec), None


def is_infer_spec(spec) -> bool:
    """True when a ``--scene`` / pipeline ``scene`` value asks for inference."""
    return isinstance(spec, str) and spec.strip().lower() == INFER_SPEC


__all__ = ["INFER_SPEC", "InferConfig", "Kinematics", "body_rest_intervals", "fit_back", "fit_seat", "fit_wall", "forward_kinematics", "infer_scene", "is_infer_spec", "resolve_scene", "rest_intervals", "smoothed_speed", "support_need"]


# ----------------------------------------------------------------------------- comparison


def label_agreement(reference, other) -> dict:
    """How far two labellings of the same clip agree: ``interval`` = fraction of frames with the
    same weightless-interval flag, ``joints`` = fraction of (frame, joint) pairs with the same
    active/weightless state, ``contacts`` = fraction of frames with the same set of contact bodies."""
    if reference.num_frames != other.num_frames:
        raise InputError(f"labels have {reference.num_frames} and {other.num_frames} frames: not the same clip")
    same_i = np.asarray(reference.weightless_interval) == np.asarray(other.weightless_interval)
    same_j = np.asarray(reference.joint_active) == np.asarray(other.joint_active)
    same_c = [set(a) == set(b) for a, b in zip(reference.contact_bodies, other.contact_bodies)]
    return {"interval": float(np.mean(same_i)), "joints": float(np.mean(same_j)), "contacts": float(np.mean(same_c))}


def box_plane(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """(point on the top face, unit normal of the top face) of a box, in the scene frame. The top
    face is the box's local +z face (so for the presets and for inferred boxes); use
    :func:`wall_face` for walls."""
    n = box.rotation_matrix()[:, 2]
    return np.asarray(box.center_m) + n * box.half_size_m[2], n


def wall_face(box: Box, toward_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit normal) of the box's vertical face that faces the point ``toward_m``."""
    R = box.rotation_matrix()
    c = np.asarray(box.center_m)
    best = None
    for k in range(3):
        for sgn in (1.0, -1.0):
            n = sgn * R[:, k]
            if abs(n[2]) > 0.5:
                continue
            p = c + n * box.half_size_m[k]
            score = float(n @ (np.asarray(toward_m) - p))
            if best is None or score > best[0]:
                best = (score, p, n)
    return best[1], best[2]
