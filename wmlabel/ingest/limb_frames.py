"""Joint orientations from joint positions alone, for sources that give none (global joint positions).

Every orientation is in the project's canonical body frame (x forward, y left, z up when the subject
stands in the rest pose) and is the identity when the joints sit where the SMPL neutral rest skeleton
has them (facing world +x):

* **pelvis**: ``F(t) · F_restᵀ`` with ``F`` the frame whose up axis points from the pelvis to the first
  spine joint present and whose left axis points from the right to the left hip;
* **spine, neck, head** (the trunk): the same two-vector frame with up along the segment (joint → the
  next trunk joint present) and left from the right to the left shoulder, so the torso's twist is kept;
* **limbs** (collars, arms, legs, hands, feet): the parent's orientation swung by the smallest rotation
  that turns the segment's rest direction (seen in the parent's frame) onto its direction now,
  ``R_j = swing(R_parent · d_rest, d) · R_parent``; the twist about the segment is the parent's
  (positions do not hold it);
* a joint with no segment below it (a wrist without a hand joint, a toe) takes its parent's orientation.
"""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot
from wmlabel.ingest.skeleton import CANONICAL_TO_SMPL, SMPL_JOINT_NAMES, neutral_skeleton

#: per SMPL joint, the joints its segment points to, in order of preference (the first present counts)
SEGMENT_END: dict[str, tuple[str, ...]] = {
    "spine1": ("spine2", "spine3", "neck", "head"),
    "spine2": ("spine3", "neck", "head"),
    "spine3": ("neck", "head"),
    "neck": ("head",),
    **{
        f"{s}_{a}": (f"{s}_{b}",)
        for s in ("left", "right")
        for a, b in (("collar", "shoulder"), ("shoulder", "elbow"), ("elbow", "wrist"), ("wrist", "hand"),
                     ("hip", "knee"), ("knee", "ankle"), ("ankle", "foot"))
    },  # fmt: skip
}
_TRUNK = ("spine1", "spine2", "spine3", "neck", "head")


def _apart(v: np.ndarray) -> bool:
    """Whether a segment (T, 3) is longer than 1 cm in most frames (0.01 m; joints duplicated in a file
    are not a segment)."""
    return bool(np.median(np.linalg.norm(v, axis=-1)) > 0.01)


def _degenerate(F: np.ndarray) -> np.ndarray:
    """(T,) frames that are not rotations (a zero segment, or left parallel to up)."""
    return ~(np.abs(np.linalg.det(F) - 1.0) < 1e-3)


def _depth(parents, j: int) -> int:
    d = 0
    while parents[j] >= 0:
        j, d = parents[j], d + 1
    return d


def _frames(P: np.ndarray, names: list[str], parents: list[int], rest: dict | None) -> dict[str, np.ndarray]:
    """World rotation (T, 3, 3) per joint for positions ``P`` (T, J, 3); ``rest``: the same frames of the
    rest skeleton (None: computing those)."""
    idx = {n: k for k, n in enumerate(names)}

    def at(n):
        return P[:, idx[n]]

    def end_of(n):  # the first segment end present and apart from the joint (not a duplicate of it)
        return next((e for e in SEGMENT_END.get(n, ()) if e in idx and _apart(at(e) - at(n))), None)

    out: dict[str, np.ndarray] = {}
    directions: dict[str, np.ndarray] = {}
    shoulders = at("left_shoulder") - at("right_shoulder")
    top = next((n for n in _TRUNK if n in idx), None)
    for j in sorted(range(len(names)), key=lambda k: _depth(parents, k)):
        n, p = names[j], parents[j]
        end = end_of(n)
        two_vector = n == "pelvis" or p < 0 or (n in _TRUNK and end is not None)
        if n == "pelvis" or p < 0:
            up = at(top) if top else (at("left_shoulder") + at("right_shoulder")) / 2
            F = rot.frame_from_left_up(at("left_hip") - at("right_hip"), up - P[:, j])
        elif two_vector:
            F = rot.frame_from_left_up(shoulders, at(end) - P[:, j])
        elif end is None or rest is None:
            F = out[names[p]]
            if end is not None:  # the rest pass: the segment's rest direction in the canonical frame
                directions[n] = at(end)[0] - P[0, j]
        else:
            R_p = out[names[p]]
            d_rest = np.einsum("tij,j->ti", R_p, rest["_dir"][n])
            F = rot.swing_matrix(d_rest, at(end) - P[:, j]) @ R_p
        if rest is not None and two_vector:
            F = F @ rest[n].T
            fallback = out[names[p]] if p >= 0 else np.eye(3)
            F = np.where(_degenerate(F)[:, None, None], fallback, F)  # a frame whose two vectors coincide
        out[n] = F
    if rest is None:
        out["_dir"] = directions
    return out


def rest_positions_canonical(names: list[str]) -> np.ndarray:
    """(J, 3) the SMPL neutral rest joints of ``names`` (SMPL names) in the canonical body frame
    (facing +x, left +y, up +z), metres."""
    J = neutral_skeleton().rest_joints_m
    return np.stack([CANONICAL_TO_SMPL.T @ J[SMPL_JOINT_NAMES.index(n)] for n in names])


def orientations_from_positions(pos_m: np.ndarray, names: list[str], parents: list[int]) -> np.ndarray:
    """(T, J, 4) wxyz joint orientations (canonical body frame → world) from joint positions ``pos_m``
    (T, J, 3), world Z-up, of SMPL-named joints (the pelvis, hips and shoulders among them); ``parents``:
    each joint's parent index in ``names`` (-1 for the root). Sign-continuous in time."""
    P = np.asarray(pos_m, dtype=np.float64)
    rest = _frames(rest_positions_canonical(names)[None], names, parents, None)
    rest = {k: (v if k == "_dir" else v[0]) for k, v in rest.items()}  # one rest frame per joint
    frames = _frames(P, names, parents, rest)
    quat = rot.quat_from_matrix(np.stack([frames[n] for n in names], axis=1))
    return np.stack([rot.quat_continuous(quat[:, j]) for j in range(len(names))], axis=1)
