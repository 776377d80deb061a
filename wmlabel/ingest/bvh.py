"""BVH reader: CMU-style and LAFAN1-style skeletons, mapped onto SMPL joint names per skeleton family.

* World: BVH files of both families are y-up; positions are turned to the project's Z-up world
  (y → z, z → −y) and put on the ground per clip (lowest stance sole at z = 0).
* Units: detected from the leg length (hip → knee → ankle) in file units: the unit among metres,
  centimetres, millimetres, inches and CMU's ASF unit (1/0.45 inch) that gives the leg length
  closest to 0.85 m; or given (``unit_m``).
* Orientations: ``R_world(t) · R_global(t) · C_rest`` where ``C_rest`` holds the canonical body axes
  (forward, left, up) of the skeleton's *zero pose* (left from the hip joints, up from hips → head).
  For CMU, whose zero pose is a standing pose facing +z, every joint's orientation is meaningful; for
  LAFAN1 (zero pose not a standing pose) only the pelvis's is, limb orientations being relative to
  the zero pose. The retarget derives feet and torso frames from positions, so it needs neither.
* Subject height: neutral stature scaled by leg length (``height_m`` overrides).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.ingest.bvh_families import FAMILIES
from wmlabel.ingest.common import clip_id_for, source_record
from wmlabel.ingest.skeleton import (
    REQUIRED_SMPL,
    SMPL_JOINT_NAMES,
    SMPL_PARENTS,
    Y_UP_TO_Z_UP,
    foot_heights_m,
    stance_floor_z,
    stature_from_leg_m,
)

UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu_asf": 0.0254 / 0.45}
TYPICAL_LEG_LENGTH_M = 0.85


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    channel_start: int = 0


@dataclass
class BvhData:
    joints: list[BvhJoint]
    frame_time_s: float
    motion: np.ndarray  # (T, C) raw channel values

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]


def normalise_name(name: str) -> str:
    """A joint name as the family tables match it: any namespace prefix (``mixamorig:``, ``rig|``)
    dropped, case and separators ignored (``mixamorig:LeftUpLeg`` = ``left_up_leg`` = ``LeftUpLeg``)."""
    base = re.split(r"[:|]", name)[-1]
    return re.sub(r"[^0-9a-z]", "", base.lower())


def parse_bvh(path: Path) -> BvhData:
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")  # a UTF-8 byte-order mark is allowed
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path) from None
    m = re.search(r"\bMOTION\b", text)
    if not text.lstrip().startswith("HIERARCHY") or m is None:
        raise InputError("not a BVH file (no HIERARCHY / MOTION sections)", path)
    tokens = text[: m.start()].split()[1:]
    joints: list[BvhJoint] = []
    stack: list[int] = []
    nch = 0
    i = 0
    pending: BvhJoint | None = None
    try:
        while i < len(tokens):
            t = tokens[i]
            if t in ("ROOT", "JOINT"):
                end = tokens.index("{", i + 1)  # a name may hold spaces ("Bip01 L Thigh")
                pending = BvhJoint(" ".join(tokens[i + 1 : end]), stack[-1] if stack else -1, np.zeros(3))
                i = end
            elif t == "End":
                pending = None
                depth = 0
                while True:  # skip the End Site block
                    i += 1
                    if tokens[i] == "{":
                        depth += 1
                    elif tokens[i] == "}":
                        depth -= 1
                        if depth == 0:
                            break
                i += 1
            elif t == "{":
                if pending is None:
                    raise ValueError("unexpected '{'")
                joints.append(pending)
                stack.append(len(joints) - 1)
                pending = None
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                joints[stack[-1]].offset = np.array([float(x) for x in tokens[i + 1 : i + 4]])
                i += 4
            elif t == "CHANNELS":
                n = int(tokens[i + 1])
                j = joints[stack[-1]]
                j.channels = tokens[i + 2 : i + 2 + n]
                j.channel_start = nch
                nch += n
                i += 2 + n
            else:
                raise ValueError(f"unexpected token '{t}'")
        lines = text[m.end() :].strip().splitlines()
        nframes = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
        rows = " ".join(lines[2:]).split()
        motion = np.array(rows, dtype=np.float64)
    except (ValueError, IndexError) as exc:
        raise InputError(f"malformed BVH ({exc})", path) from None
    if not joints or not (np.isfinite(frame_time) and frame_time > 0) or nframes < 1:
        raise InputError("BVH without joints, frames or a positive frame time", path)
    if nch == 0:
        raise InputError("BVH skeleton has no CHANNELS: there is no motion to read", path)
    # the header's frame count is checked against the data (so the arrays built from it are bounded by the file)
    if motion.size != nframes * nch:
        held = f"{motion.size // nch} frames" + (f" and {motion.size % nch} values" if motion.size % nch else "")
        raise InputError(
            f"BVH header says Frames: {nframes} but the data holds {held} of {nch} channels", path
        )
    motion = motion.reshape(nframes, nch)
    if not np.isfinite(motion).all():
        raise InputError("non-finite values in the BVH motion", path)
    return BvhData(joints, frame_time, motion)


def _euler_intrinsic(axes: str, angles_rad: np.ndarray) -> np.ndarray:
    """(T, 3, 3) = R_axes[0](a0) · R_axes[1](a1) · ... (intrinsic, BVH channel order), via scipy."""
    return rot.matrix_from_euler_intrinsic(axes, angles_rad)


def bvh_fk(data: BvhData) -> tuple[np.ndarray, np.ndarray]:
    """Global positions (T, N, 3, file units) and rotations (T, N, 3, 3) of every BVH joint, file frame."""
    T = len(data.motion)
    N = len(data.joints)
    pos = np.zeros((T, N, 3))
    R = np.zeros((T, N, 3, 3))
    for k, j in enumerate(data.joints):
        vals = data.motion[:, j.channel_start : j.channel_start + len(j.channels)]
        local_t = np.broadcast_to(j.offset, (T, 3)).copy()
        rot_axes, rot_cols = "", []
        for c, name in enumerate(j.channels):
            lname = name.lower()
            if lname.endswith("position"):
                local_t[:, "xyz".index(lname[0])] = vals[:, c]
            elif lname.endswith("rotation"):
                rot_axes += lname[0].upper()
                rot_cols.append(c)
        # BVH: rotation channels apply in the listed order as intrinsic rotations (R = R1·R2·R3)
        R_local = (
            _euler_intrinsic(rot_axes, np.radians(vals[:, rot_cols]))
            if rot_axes
            else np.broadcast_to(np.eye(3), (T, 3, 3))
        )
        if j.parent < 0:
            R[:, k] = R_local
            pos[:, k] = local_t
        else:
            R[:, k] = R[:, j.parent] @ R_local
            pos[:, k] = pos[:, j.parent] + np.einsum("tij,tj->ti", R[:, j.parent], local_t)
    return pos, R


def family_table(fam: str, names: list[str]) -> dict[str, str]:
    """BVH joint name (as in the file) → SMPL name, for the joints of ``names`` that family ``fam`` maps
    (names matched by :func:`normalise_name`: exact matches first, then, for SMPL joints still unmapped,
    the longest family name that ends the joint's name, so a rig prefix such as ``Character1_`` or
    ``Bip01`` is passed over; each SMPL joint takes one BVH joint, the first in file order). A rig with
    fewer spine joints than the family maps the ones it has (a single ``Spine`` → spine1); the retarget
    takes the missing ones from their nearest SMPL ancestor."""
    table = {normalise_name(k): v for k, v in FAMILIES[fam].items()}
    by_length = sorted(table, key=len, reverse=True)
    out: dict[str, str] = {}
    for suffix in (False, True):  # exact matches first
        for n in names:
            norm = normalise_name(n)
            key = (
                next((k for k in by_length if norm.endswith(k)), None) if suffix else (norm if norm in table else None)
            )
            if n not in out and key is not None and table[key] not in out.values():
                out[n] = table[key]
    return out


def detect_family(names: list[str], path: Path) -> str:
    """The family mapping every required joint and the most joints overall; else an error naming the
    *source* joints the closest family lacks."""
    best, best_score = None, -1
    closest, closest_missing = None, None
    for fam in FAMILIES:
        mapped = set(family_table(fam, names).values())
        missing = [r for r in REQUIRED_SMPL if r not in mapped]
        if not missing and len(mapped) > best_score:
            best, best_score = fam, len(mapped)
        if closest_missing is None or len(missing) < len(closest_missing):
            closest, closest_missing = fam, missing
    if best is None:
        inv = {v: k for k, v in FAMILIES[closest].items()}
        lacking = ", ".join(f"'{inv[r]}' ({r})" for r in closest_missing)
        raise InputError(
            f"BVH skeleton cannot be mapped: no source joint {lacking} of the nearest family '{closest}' "
            f"(families: {', '.join(FAMILIES)}); joints: {', '.join(names[:12])}...",
            path,
        )
    return best


def _rest_positions(data: BvhData) -> np.ndarray:
    P = np.zeros((len(data.joints), 3))
    for k, j in enumerate(data.joints):
        P[k] = j.offset if j.parent < 0 else P[j.parent] + j.offset
    return P


def leg_length_units(data: BvhData, table: dict[str, str]) -> float:
    inv = {v: k for k, v in table.items()}
    idx = {
        n: data.names.index(inv[n])
        for n in ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
    }
    P = _rest_positions(data)
    legs = [
        np.linalg.norm(P[idx[f"{s}_knee"]] - P[idx[f"{s}_hip"]])
        + np.linalg.norm(P[idx[f"{s}_ankle"]] - P[idx[f"{s}_knee"]])
        for s in ("left", "right")
    ]
    return float(np.mean(legs))


def detect_unit_m(leg_units: float) -> tuple[str, float]:
    """The unit whose leg length is nearest (in ratio) to a typical adult's."""
    name = min(UNITS_M, key=lambda u: abs(np.log(max(leg_units * UNITS_M[u], 1e-9) / TYPICAL_LEG_LENGTH_M)))
    return name, UNITS_M[name]


def zero_pose_axes(data: BvhData, bvh_of: dict[str, str]) -> np.ndarray:
    """(3, 3) canonical body axes of the zero pose in file coordinates (y-up file): columns forward,
    left (from the hips), up (pelvis → head, or the highest mapped joint above it)."""
    P0 = _rest_positions(data)
    left = P0[data.names.index(bvh_of["left_hip"])] - P0[data.names.index(bvh_of["right_hip"])]
    top = bvh_of.get("head", bvh_of.get("neck", bvh_of.get("spine3", bvh_of["left_shoulder"])))
    up = P0[data.names.index(top)] - P0[data.names.index(bvh_of["pelvis"])]
    up = up / np.linalg.norm(up)
    left = left - up * np.dot(left, up)
    left = left / np.linalg.norm(left)
    return np.stack([np.cross(left, up), left, up], axis=1)


def read_bvh(path: str | Path, height_m: float | None = None, unit_m: float | None = None, family: str | None = None):
    """One BVH clip → [HumanMotion] with the SMPL joints the family maps (positions in m, Z-up)."""
    from wmlabel.motion import HumanMotion

    path = Path(path)
    data = parse_bvh(path)
    fam = family or detect_family(data.names, path)
    if fam not in FAMILIES:
        raise InputError(f"unknown BVH family '{fam}' (known: {', '.join(FAMILIES)})")
    table = family_table(fam, data.names)
    leg_u = leg_length_units(data, table)
    if unit_m is None:
        unit_name, unit = detect_unit_m(leg_u)
    else:
        unit_name, unit = "given", float(unit_m)
    # SMPL joints present, in SMPL order
    bvh_of = {v: k for k, v in table.items()}
    smpl_names = [n for n in SMPL_JOINT_NAMES if n in bvh_of]
    cols = [data.names.index(bvh_of[n]) for n in smpl_names]
    parents = []
    for n in smpl_names:  # nearest SMPL ancestor that is present
        p = SMPL_PARENTS[SMPL_JOINT_NAMES.index(n)]
        while p >= 0 and SMPL_JOINT_NAMES[p] not in bvh_of:
            p = SMPL_PARENTS[p]
        parents.append(-1 if p < 0 else smpl_names.index(SMPL_JOINT_NAMES[p]))
    pos_u, R = bvh_fk(data)
    C = zero_pose_axes(data, bvh_of)
    W = Y_UP_TO_Z_UP
    pos = np.einsum("ij,tnj->tni", W, pos_u[:, cols]) * unit
    Rw = np.einsum("ij,tnjk,kl->tnil", W, R[:, cols], C)
    quat = rot.quat_from_matrix(Rw)
    quat = np.stack([rot.quat_continuous(quat[:, j]) for j in range(quat.shape[1])], axis=1)
    fps = 1.0 / data.frame_time_s
    if abs(fps - round(fps)) < 1e-3 * fps:
        fps = float(round(fps))
    est_height = stature_from_leg_m(leg_u * unit)
    h = float(height_m) if height_m is not None else est_height
    ankle_h, toe_h = foot_heights_m(h)
    floor_z = stance_floor_z(pos, smpl_names, fps, ankle_h, toe_h)
    pos[..., 2] -= floor_z
    md = {
        "source": source_record(path, f"bvh_{fam}"),
        "ingest": {
            "bvh_family": fam,
            "unit": unit_name,
            "unit_m": unit,
            "source_fps": fps,
            "floor_shift_m": -floor_z,
            "leg_length_m": leg_u * unit,
            "height_estimated_m": est_height,
            "ankle_height_m": ankle_h,
            "toe_height_m": toe_h,
            "bvh_joints": [bvh_of[n] for n in smpl_names],
        },
    }
    return [
        HumanMotion(
            clip_id=clip_id_for(path),
            fps=fps,
            joint_names=smpl_names,
            joint_parents=parents,
            joint_pos_m=pos,
            joint_quat_wxyz=quat,
            subject_height_m=h,
            metadata=md,
        )
    ]
