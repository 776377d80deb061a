"""Joint layouts of global-joint-position files: per preset, the joint order and each joint's SMPL name.

``smplh``, ``smplx``, ``lafan`` and ``mocap`` are the four layouts of holosoma-retargeting (its
``config_types/data_type.py``: ``SMPLH_DEMO_JOINTS``, ``SMPLX_DEMO_JOINTS``, ``LAFAN_DEMO_JOINTS``,
``MOCAP_DEMO_JOINTS``), Z-up; ``smpl22`` is HumanML3D's ``new_joints`` (the first 22 SMPL joints,
Y-up); ``amp15`` is the 15-body humanoid of physics-animation motion clips (each body's origin,
Z-up). A joint with no SMPL counterpart (fingers but the middle finger's base, holosoma's
``*FootMod``) is read and checked but not used.

Names are matched case- and separator-insensitively, with ``L_`` / ``R_`` read as ``left_`` /
``right_`` (``L_Hip`` = ``left_hip`` = ``LeftHip``), so SMPL-family files written with either
spelling are recognised.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES

_FINGERS = tuple(f"{f}{k}" for f in ("Index", "Middle", "Pinky", "Ring", "Thumb") for k in (1, 2, 3))
_MOCAP_FINGERS = tuple(f"{f}{k}" for f in ("Thumb", "Index", "Middle", "Ring", "Pinky") for k in (1, 2, 3))


@dataclass(frozen=True)
class Layout:
    """A preset: ``joints`` in file order, ``smpl`` = file joint → SMPL joint name (joints the retarget
    can use), ``up_axis`` the world's up axis when the file does not say (``"z"`` or ``"y"``),
    ``stand_in`` = SMPL joint standing in for a file joint with no SMPL counterpart (used only to write
    such a file from SMPL-named positions, :func:`wmlabel.ingest.positions.layout_positions`)."""

    name: str
    joints: tuple[str, ...]
    smpl: dict[str, str]
    up_axis: str = "z"
    description: str = ""
    stand_in: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        assert set(self.smpl) <= set(self.joints), self.name
        assert set(self.smpl.values()) <= set(SMPL_JOINT_NAMES), self.name
        assert len(set(self.smpl.values())) == len(self.smpl), self.name
        assert len({normalise_joint_name(n) for n in self.joints}) == len(self.joints), self.name

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    def key_of(self) -> dict[str, str]:
        """Normalised name → this layout's spelling of it."""
        return {normalise_joint_name(n): n for n in self.joints}


def normalise_joint_name(name: str) -> str:
    """A joint name as layouts match it: ``L_`` / ``R_`` prefixes read as left / right, a namespace
    prefix (``mixamorig:``) dropped, case and separators ignored."""
    base = re.split(r"[:|]", str(name).strip())[-1]
    base = re.sub(r"^([LR])[_ .-]", lambda m: "left_" if m.group(1) == "L" else "right_", base)
    return re.sub(r"[^0-9a-z]", "", base.lower())


_SMPLH_BODY = ("Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Toe", "R_Hip", "R_Knee", "R_Ankle", "R_Toe",
               "Torso", "Spine", "Chest", "Neck", "Head")  # fmt: skip
_SMPLH_ARM = ("Thorax", "Shoulder", "Elbow", "Wrist")
SMPLH = Layout(
    name="smplh",
    joints=_SMPLH_BODY
    + tuple(f"L_{n}" for n in _SMPLH_ARM + _FINGERS)
    + tuple(f"R_{n}" for n in _SMPLH_ARM + _FINGERS),
    smpl={
        "Pelvis": "pelvis", "Torso": "spine1", "Spine": "spine2", "Chest": "spine3", "Neck": "neck", "Head": "head",
        **{f"{p}_{k}": f"{s}_{v}" for p, s in (("L", "left"), ("R", "right")) for k, v in (
            ("Hip", "hip"), ("Knee", "knee"), ("Ankle", "ankle"), ("Toe", "foot"), ("Thorax", "collar"),
            ("Shoulder", "shoulder"), ("Elbow", "elbow"), ("Wrist", "wrist"), ("Middle1", "hand"))},
    },  # fmt: skip
    description="holosoma-retargeting SMPL-H, 52 joints (22 body + 2 x 15 fingers, depth-first), Z-up",
    stand_in={f"{p}_{f}": f"{s}_hand" for p, s in (("L", "left"), ("R", "right")) for f in _FINGERS},
)

SMPLX = Layout(
    name="smplx",
    joints=("Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3",
            "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
            "R_Elbow", "L_Wrist", "R_Wrist"),  # fmt: skip
    smpl=dict(zip(
        ("Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3",
         "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
         "R_Elbow", "L_Wrist", "R_Wrist"), SMPL_JOINT_NAMES[:22])),  # fmt: skip
    description="holosoma-retargeting SMPL-X body, the first 22 SMPL joints in SMPL order, Z-up",
)

_LAFAN_LEG = (("UpLeg", "hip"), ("Leg", "knee"), ("Foot", "ankle"), ("ToeBase", "foot"))
_LAFAN_ARM = (("Shoulder", "collar"), ("Arm", "shoulder"), ("ForeArm", "elbow"), ("Hand", "wrist"))
LAFAN = Layout(
    name="lafan",
    joints=("Hips", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "LeftUpLeg", "LeftLeg", "LeftFoot",
            "LeftToeBase", "Spine", "Spine1", "Spine2", "Neck", "Head", "RightShoulder", "RightArm", "RightForeArm",
            "RightHand", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"),  # fmt: skip
    smpl={
        "Hips": "pelvis", "Spine": "spine1", "Spine1": "spine2", "Spine2": "spine3", "Neck": "neck", "Head": "head",
        **{f"{p}{k}": f"{s}_{v}" for p, s in (("Left", "left"), ("Right", "right"))
           for k, v in _LAFAN_LEG + _LAFAN_ARM},
    },  # fmt: skip
    description="holosoma-retargeting LAFAN1, 22 joints (Ubisoft LAFAN1 names, toe = ToeBase), Z-up",
)

MOCAP = Layout(
    name="mocap",
    joints=("Hips", "Spine", "Spine1", "Neck", "Head")
    + tuple(f"Left{n}" for n in ("Shoulder", "Arm", "ForeArm", "Hand") + tuple(f"Hand{f}" for f in _MOCAP_FINGERS))
    + tuple(f"Right{n}" for n in ("Shoulder", "Arm", "ForeArm", "Hand") + tuple(f"Hand{f}" for f in _MOCAP_FINGERS))
    + ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase",
       "LeftFootMod", "RightFootMod"),  # fmt: skip
    smpl={
        "Hips": "pelvis", "Spine": "spine1", "Spine1": "spine3", "Neck": "neck", "Head": "head",
        **{f"{p}{k}": f"{s}_{v}" for p, s in (("Left", "left"), ("Right", "right"))
           for k, v in _LAFAN_LEG + _LAFAN_ARM + (("HandMiddle1", "hand"),)},
    },  # fmt: skip
    description="holosoma-retargeting motion-capture (climbing) layout, 53 joints with fingers, Z-up",
    stand_in={
        **{f"{p}Hand{f}": f"{s}_hand" for p, s in (("Left", "left"), ("Right", "right")) for f in _MOCAP_FINGERS},
        "LeftFootMod": "left_foot",
        "RightFootMod": "right_foot",
    },
)

SMPL22 = Layout(
    name="smpl22",
    joints=SMPL_JOINT_NAMES[:22],
    smpl={n: n for n in SMPL_JOINT_NAMES[:22]},
    up_axis="y",
    description="HumanML3D new_joints: the first 22 SMPL joints in SMPL order, Y-up",
)

_AMP_ARM = (("upper_arm", "shoulder"), ("lower_arm", "elbow"), ("hand", "wrist"))
_AMP_LEG = (("thigh", "hip"), ("shin", "knee"), ("foot", "ankle"))
AMP15 = Layout(
    name="amp15",
    joints=("pelvis", "torso", "head", "right_upper_arm", "right_lower_arm", "right_hand", "left_upper_arm",
            "left_lower_arm", "left_hand", "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin",
            "left_foot"),  # fmt: skip
    # each body's origin is the joint it turns about: torso at the abdomen (SMPL spine2's height), head at the neck
    smpl={
        "pelvis": "pelvis", "torso": "spine2", "head": "neck",
        **{f"{s}_{k}": f"{s}_{v}" for s in ("left", "right") for k, v in _AMP_ARM + _AMP_LEG},
    },  # fmt: skip
    description="15-body physics-animation humanoid (AMP / ASE clips): each body's origin, Z-up",
)

#: the presets, in the order an ``.npz`` with joint names but no ``--layout`` is matched against them
LAYOUTS: dict[str, Layout] = {lay.name: lay for lay in (SMPLH, SMPLX, LAFAN, MOCAP, AMP15, SMPL22)}
