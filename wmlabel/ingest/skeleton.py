"""The SMPL skeleton: joint names, parents, rest joints, and forward kinematics matching ``smplx``.

Conventions (used by every reader and by the retarget; see ``docs/retarget.md``):

* **SMPL FK, exactly as smplx's ``lbs``.** With rest joints ``J`` (24, 3) in the SMPL model frame and
  local rotations ``R_i`` (axis-angle → matrix), the global transforms are ``G_0 = [R_0 | J_0]`` and
  ``G_i = G_parent(i) ∘ [R_i | J_i − J_parent(i)]``; posed joint *i* sits at ``t(G_i) + transl``.
  Hence **pelvis_world = J_0 + transl**: the root rotation turns the body *about the pelvis joint*,
  it does not move the pelvis, and ``transl`` is the pelvis' displacement from its rest position
  ``J_0`` (which is *not* zero: about (0, −0.22, 0.03) m for the neutral body).
* ``smpl_fk`` works in the input's own world frame (AMASS: Z-up world, the root rotation already
  containing SMPL's y-up → z-up turn; GVHMR: y-up). Its orientations are SMPL's global joint
  rotations (joint frame = SMPL model frame at rest: x left, y up, z forward).
* A :class:`~wmlabel.motion.HumanMotion` stores joint orientations in the project's **canonical
  body frame**: x forward, y left, z up *when the subject stands in the rest pose*. So for SMPL,
  ``q_canonical = q_smpl_global ⊗ C`` with ``C`` = :data:`CANONICAL_TO_SMPL` (canonical axes in SMPL
  axes). A subject in the rest pose facing world +x has identity quaternions everywhere, which is
  also how the robot's bodies are oriented in its zero pose.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from wmlabel import rotations as rot

SMPL_JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
#: parent index of each SMPL joint (-1 for the pelvis), SMPL's kinematic tree
SMPL_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
NUM_SMPL_JOINTS = 24

#: rotation matrix whose columns are the canonical body axes (forward, left, up) written in the
#: SMPL model frame (x left, y up, z forward): forward = +z, left = +x, up = +y.
CANONICAL_TO_SMPL = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
#: SMPL y-up world → project Z-up world (rotation of +90° about x: y → z, z → −y).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: stature (m) assumed for the mean-shape SMPL neutral body of the bundled skeleton
NEUTRAL_STATURE_M = 1.70
#: heights above a flat sole, at rest, of the ankle and the foot (toe-base) joints, neutral body (m)
NEUTRAL_ANKLE_HEIGHT_M = 0.08
NEUTRAL_TOE_HEIGHT_M = 0.025


@dataclass(frozen=True)
class Skeleton:
    """An SMPL-topology skeleton at rest, in the SMPL model frame (y up, x left, z forward), metres.

    ``rest_joints_m`` are absolute rest positions (``J`` of smplx: pelvis included, not at the
    origin). ``ankle_height_m`` / ``toe_height_m`` say how high the ankle and foot joints sit above
    the sole of a flat foot; readers use them to put the floor at z = 0.
    """

    rest_joints_m: np.ndarray  # (24, 3)
    height_m: float
    ankle_height_m: float
    toe_height_m: float
    source: str = "neutral"  # "neutral" or "smplx:<model file>"
    joint_names: tuple[str, ...] = SMPL_JOINT_NAMES
    parents: tuple[int, ...] = SMPL_PARENTS
    scale: float = 1.0  # factor applied to the source skeleton (neutral: height / NEUTRAL_STATURE_M)
    extra: dict = field(default_factory=dict)

    @property
    def offsets_m(self) -> np.ndarray:
        """(24, 3) rest offset of each joint from its parent (the pelvis: its absolute rest position)."""
        J = np.asarray(self.rest_joints_m)
        out = J.copy()
        for i, p in enumerate(self.parents):
            if p >= 0:
                out[i] = J[i] - J[p]
        return out


@lru_cache(maxsize=1)
def _neutral_offsets() -> np.ndarray:
    data = json.loads((Path(__file__).with_name("smpl_neutral_skeleton.json")).read_text())
    names = [j["name"] for j in data["joints"]]
    if tuple(names) != SMPL_JOINT_NAMES:
        raise RuntimeError("smpl_neutral_skeleton.json is not in SMPL joint order")
    return np.array([j["offset_m"] for j in data["joints"]], dtype=np.float64)


#: the SMPL joints the retarget needs from every source (its position targets and the pelvis / torso frames)
REQUIRED_SMPL = (
    "pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)  # fmt: skip


def rest_joints_from_offsets(offsets_m: np.ndarray, parents=SMPL_PARENTS) -> np.ndarray:
    J = np.array(offsets_m, dtype=np.float64)
    for i, p in enumerate(parents):
        if p >= 0:
            J[i] = J[p] + J[i]
    return J


def neutral_skeleton(height_m: float | None = None) -> Skeleton:
    """The bundled SMPL neutral skeleton (mean shape), uniformly scaled to ``height_m`` (stature, m).

    ``None`` keeps the mean shape (stature :data:`NEUTRAL_STATURE_M`). Uniform scaling keeps the
    body's proportions; only a real body model (``smplx``) knows a subject's own proportions.
    """
    s = 1.0 if height_m is None else float(height_m) / NEUTRAL_STATURE_M
    if not np.isfinite(s) or s <= 0:
        raise ValueError(f"height_m must be positive, got {height_m}")
    return Skeleton(
        rest_joints_m=rest_joints_from_offsets(_neutral_offsets()) * s,
        height_m=NEUTRAL_STATURE_M * s,
        ankle_height_m=NEUTRAL_ANKLE_HEIGHT_M * s,
        toe_height_m=NEUTRAL_TOE_HEIGHT_M * s,
        source="neutral",
        scale=s,
    )


def smpl_fk(
    global_orient_aa: np.ndarray,
    body_pose_aa: np.ndarray,
    transl_m: np.ndarray,
    skeleton: Skeleton,
) -> tuple[np.ndarray, np.ndarray]:
    """SMPL forward kinematics (smplx's ``lbs`` joint chain), in the input's world frame.

    global_orient_aa: (T, 3) root axis-angle (rad); body_pose_aa: (T, 21, 3) or (T, 23, 3) (or
    flattened (T, 63) / (T, 69)) local axis-angles of joints 1..21 (SMPL-H/SMPL-X bodies; the hand
    joints 22, 23 then stay at rest relative to the wrists) or 1..23 (SMPL); transl_m: (T, 3).

    Returns ``joint_pos_m`` (T, 24, 3) with ``joint_pos[:, 0] = J_0 + transl`` and
    ``joint_quat_wxyz`` (T, 24, 4): SMPL global joint rotations (SMPL joint frame → input world).
    """
    go = np.asarray(global_orient_aa, dtype=np.float64).reshape(-1, 3)
    T = len(go)
    bp = np.asarray(body_pose_aa, dtype=np.float64).reshape(T, -1, 3)
    nb = bp.shape[1]
    if nb not in (21, 23):
        raise ValueError(f"body_pose has {nb} joints per frame, expected 21 or 23")
    tr = np.asarray(transl_m, dtype=np.float64).reshape(T, 3)
    local_aa = np.zeros((T, NUM_SMPL_JOINTS, 3))
    local_aa[:, 0] = go
    local_aa[:, 1 : 1 + nb] = bp
    R_local = rot.matrix_from_rotvec(local_aa)  # (T, 24, 3, 3)
    offsets = skeleton.offsets_m
    R_glob = np.empty_like(R_local)
    pos = np.empty((T, NUM_SMPL_JOINTS, 3))
    R_glob[:, 0] = R_local[:, 0]
    pos[:, 0] = offsets[0]
    for i in range(1, NUM_SMPL_JOINTS):
        p = skeleton.parents[i]
        R_glob[:, i] = R_glob[:, p] @ R_local[:, i]
        pos[:, i] = pos[:, p] + R_glob[:, p] @ offsets[i]
    pos += tr[:, None, :]
    quat = rot.quat_from_matrix(R_glob)
    return pos, quat


def smpl_to_canonical_quat(quat_smpl_wxyz: np.ndarray) -> np.ndarray:
    """SMPL global joint rotations → canonical-body-frame rotations (``q ⊗ C``, see module doc)."""
    C = rot.quat_from_matrix(CANONICAL_TO_SMPL)
    return rot.quat_mul(quat_smpl_wxyz, np.broadcast_to(C, np.shape(quat_smpl_wxyz)))


def sole_height_per_frame(
    joint_pos_m: np.ndarray, joint_names, ankle_height_m: float, toe_height_m: float
) -> np.ndarray:
    """(T,) estimated lowest sole point per frame (m, Z-up): min over feet of ankle z − ankle height
    and toe-base z − toe height. Needs joints named ``left/right_ankle`` and ``left/right_foot``."""
    names = list(joint_names)
    z = np.asarray(joint_pos_m)[..., 2]
    cands = []
    for side in ("left", "right"):
        if f"{side}_ankle" in names:
            cands.append(z[:, names.index(f"{side}_ankle")] - ankle_height_m)
        if f"{side}_foot" in names:
            cands.append(z[:, names.index(f"{side}_foot")] - toe_height_m)
    if not cands:
        return z.min(axis=1)
    return np.min(np.stack(cands, axis=1), axis=1)


def stature_from_leg_m(leg_m: float) -> float:
    """The SMPL neutral stature (m) scaled by the ratio of ``leg_m`` (hip → knee → ankle, m) to the neutral body's
    leg length: the subject height a reader assumes when the source gives none."""
    off = neutral_skeleton().offsets_m
    i = {n: SMPL_JOINT_NAMES.index(n) for n in ("left_knee", "left_ankle", "right_knee", "right_ankle")}
    neutral_leg = np.mean(
        [np.linalg.norm(off[i[f"{s}_knee"]]) + np.linalg.norm(off[i[f"{s}_ankle"]]) for s in ("left", "right")]
    )
    return NEUTRAL_STATURE_M * leg_m / float(neutral_leg)


def foot_heights_m(stature_m: float) -> tuple[float, float]:
    """(ankle, toe) joint heights above the sole (m) of the neutral body scaled to a subject of ``stature_m``."""
    s = stature_m / NEUTRAL_STATURE_M
    return NEUTRAL_ANKLE_HEIGHT_M * s, NEUTRAL_TOE_HEIGHT_M * s


def stance_floor_z(joint_pos_m: np.ndarray, joint_names, fps: float, ankle_height_m: float, toe_height_m: float,
                   speed_threshold_m_s: float = 0.25) -> float:
    """Floor height (m) of a clip: the lowest sole estimate over its *stance* frames.

    A frame is stance when the lowest foot joint moves slower than ``speed_threshold_m_s``; the floor
    is the 5th percentile of the per-frame sole estimate over those frames (robust to a glitch
    frame), falling back to all frames when none is stance.
    """
    from wmlabel.motion import finite_difference

    sole = sole_height_per_frame(joint_pos_m, joint_names, ankle_height_m, toe_height_m)
    names = list(joint_names)
    foot_idx = [names.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot") if n in names]
    if len(sole) >= 3 and foot_idx:
        p = np.asarray(joint_pos_m)[:, foot_idx]
        speed = np.linalg.norm(finite_difference(p, fps), axis=-1)  # (T, F)
        lowest = np.argmin(p[..., 2], axis=1)
        stance = speed[np.arange(len(p)), lowest] < speed_threshold_m_s
        if stance.sum() >= 3:
            sole = sole[stance]
    return float(np.percentile(sole, 5.0))


def human_motion_from_smpl(
    global_orient_aa: np.ndarray,
    body_pose_aa: np.ndarray,
    transl_m: np.ndarray,
    fps: float,
    clip_id: str,
    skeleton: Skeleton | None = None,
    y_up: bool = False,
    floor: str | float = "stance",
    metadata: dict | None = None,
):
    """SMPL parameters → :class:`~wmlabel.motion.HumanMotion` (Z-up world, metres, canonical joint
    frames, floor at z = 0).

    ``y_up``: the parameters live in a y-up world (GVHMR, raw SMPL); they are turned to Z-up first.
    ``floor``: ``"stance"`` shifts z so the lowest sole over the stance frames is at 0 (needed when the
    floor height is unknown, or when a neutral skeleton replaces the subject's own legs); a number is
    the known floor height (m, in the Z-up world) to subtract, e.g. ``0.0`` for AMASS with its real
    body model. The shift applied is recorded in ``metadata["ingest"]["floor_shift_m"]``.
    """
    from wmlabel.motion import HumanMotion

    skel = skeleton if skeleton is not None else neutral_skeleton()
    pos, quat = smpl_fk(global_orient_aa, body_pose_aa, transl_m, skel)
    if y_up:
        qW = rot.quat_from_matrix(Y_UP_TO_Z_UP)
        pos = pos @ Y_UP_TO_Z_UP.T
        quat = rot.quat_mul(np.broadcast_to(qW, quat.shape), quat)
    quat = smpl_to_canonical_quat(quat)
    quat = np.stack([rot.quat_continuous(quat[:, j]) for j in range(quat.shape[1])], axis=1)
    if floor == "stance":
        floor_z = stance_floor_z(pos, SMPL_JOINT_NAMES, fps, skel.ankle_height_m, skel.toe_height_m)
    else:
        floor_z = float(floor)
    pos = pos.copy()
    pos[..., 2] -= floor_z
    md = dict(metadata or {})
    ingest = dict(md.get("ingest", {}))
    ingest.update(skeleton=skel.source, skeleton_scale=float(skel.scale), floor_shift_m=-floor_z,
                  ankle_height_m=float(skel.ankle_height_m), toe_height_m=float(skel.toe_height_m))
    md["ingest"] = ingest
    return HumanMotion(
        clip_id=clip_id,
        fps=float(fps),
        joint_names=list(SMPL_JOINT_NAMES),
        joint_parents=list(SMPL_PARENTS),
        joint_pos_m=pos,
        joint_quat_wxyz=quat,
        subject_height_m=float(skel.height_m),
        metadata=md,
    )
