"""BVH skeleton families: per family, BVH joint name → SMPL joint name (matched through
:func:`wmlabel.ingest.bvh.normalise_name`, so case, separators and namespace prefixes do not matter)."""

from __future__ import annotations

#: BVH joint name → SMPL joint name, per skeleton family
FAMILIES: dict[str, dict[str, str]] = {
    # CMU converted from ASF with the ASF joint names (as in the CMU sample, 131_01)
    "cmu_asf": {
        "Hips": "pelvis",
        "LeftHip": "left_hip",
        "LeftKnee": "left_knee",
        "LeftAnkle": "left_ankle",
        "LeftToe": "left_foot",
        "RightHip": "right_hip",
        "RightKnee": "right_knee",
        "RightAnkle": "right_ankle",
        "RightToe": "right_foot",
        "Chest": "spine1",
        "Chest2": "spine3",
        "Neck": "neck",
        "Head": "head",
        "LeftCollar": "left_collar",
        "LeftShoulder": "left_shoulder",
        "LeftElbow": "left_elbow",
        "LeftWrist": "left_wrist",
        "LFingers": "left_hand",
        "RightCollar": "right_collar",
        "RightShoulder": "right_shoulder",
        "RightElbow": "right_elbow",
        "RightWrist": "right_wrist",
        "RFingers": "right_hand",
    },
    # CMU, cgspeed/"Motionbuilder-friendly" naming (LeftUpLeg, LowerBack, LeftToeBase, ...)
    "cmu": {
        "Hips": "pelvis",
        "LeftUpLeg": "left_hip",
        "LeftLeg": "left_knee",
        "LeftFoot": "left_ankle",
        "LeftToeBase": "left_foot",
        "RightUpLeg": "right_hip",
        "RightLeg": "right_knee",
        "RightFoot": "right_ankle",
        "RightToeBase": "right_foot",
        "Spine": "spine1",
        "Spine1": "spine3",
        "Neck1": "neck",
        "Head": "head",
        "LeftShoulder": "left_collar",
        "LeftArm": "left_shoulder",
        "LeftForeArm": "left_elbow",
        "LeftHand": "left_wrist",
        "LeftFingerBase": "left_hand",
        "RightShoulder": "right_collar",
        "RightArm": "right_shoulder",
        "RightForeArm": "right_elbow",
        "RightHand": "right_wrist",
        "RightFingerBase": "right_hand",
    },
    # Ubisoft LAFAN1
    "lafan1": {
        "Hips": "pelvis",
        "LeftUpLeg": "left_hip",
        "LeftLeg": "left_knee",
        "LeftFoot": "left_ankle",
        "LeftToe": "left_foot",
        "RightUpLeg": "right_hip",
        "RightLeg": "right_knee",
        "RightFoot": "right_ankle",
        "RightToe": "right_foot",
        "Spine": "spine1",
        "Spine1": "spine2",
        "Spine2": "spine3",
        "Neck": "neck",
        "Head": "head",
        "LeftShoulder": "left_collar",
        "LeftArm": "left_shoulder",
        "LeftForeArm": "left_elbow",
        "LeftHand": "left_wrist",
        "RightShoulder": "right_collar",
        "RightArm": "right_shoulder",
        "RightForeArm": "right_elbow",
        "RightHand": "right_wrist",
    },
}
# Mixamo (``mixamorig:`` prefixed names, matched after the prefix is stripped): LAFAN1-like, toe = ToeBase
FAMILIES["mixamo"] = {
    **{k: v for k, v in FAMILIES["lafan1"].items() if not k.endswith("Toe")},
    "LeftToeBase": "left_foot",
    "RightToeBase": "right_foot",
}
# 3ds Max Biped ("Bip01 L Thigh", ...; the "Bip01 " prefix is matched as a name prefix)
FAMILIES["biped"] = {
    "Pelvis": "pelvis", "L Thigh": "left_hip", "L Calf": "left_knee", "L Foot": "left_ankle", "L Toe0": "left_foot",
    "R Thigh": "right_hip", "R Calf": "right_knee", "R Foot": "right_ankle", "R Toe0": "right_foot",
    "Spine": "spine1", "Spine1": "spine2", "Spine2": "spine3", "Neck": "neck", "Head": "head",
    "L Clavicle": "left_collar", "L UpperArm": "left_shoulder", "L Forearm": "left_elbow", "L Hand": "left_wrist",
    "R Clavicle": "right_collar", "R UpperArm": "right_shoulder", "R Forearm": "right_elbow", "R Hand": "right_wrist",
}  # fmt: skip
