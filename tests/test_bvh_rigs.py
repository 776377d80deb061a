"""BVH rigs beyond CMU and LAFAN1: Mixamo (``mixamorig:`` names), a single spine joint, a UTF-8 BOM, and a
rig that cannot be mapped (the error names the missing source joint). The files are built here."""

from __future__ import annotations

import numpy as np
import pytest

from wmlabel.errors import InputError
from wmlabel.ingest import read_source
from wmlabel.retarget import retarget


def _leg(side: str, sx: float, names: dict) -> tuple:
    return (
        names["up"].format(side),
        (sx * 10, -8, 0),
        [
            (
                names["leg"].format(side),
                (0, -42, 0),
                [(names["foot"].format(side), (0, -42, 0), [(names["toe"].format(side), (0, -5, 12), [])])],
            )
        ],
    )


def _arm(side: str, sx: float, names: dict) -> tuple:
    return (
        names["collar"].format(side),
        (sx * 5, 15, 0),
        [
            (
                names["arm"].format(side),
                (sx * 12, 0, 0),
                [(names["fore"].format(side), (sx * 26, 0, 0), [(names["hand"].format(side), (sx * 25, 0, 0), [])])],
            )
        ],
    )


def _rig(prefix: str, spine: list[str], names: dict, sides=("Left", "Right")) -> tuple:
    """A humanoid in cm, y-up, facing +z: hips, legs, a spine chain of the given joints, neck, head, arms."""
    top = (names["neck"], (0, 18, 0), [(names["head"], (0, 10, 0), [])])
    chain = [top, _arm(sides[0], 1, names), _arm(sides[1], -1, names)]
    for k, j in enumerate(reversed(spine)):
        chain = [(j, (0, 36 / len(spine) if k else 12, 0), chain)]
    root = (names["hips"], (0, 0, 0), [_leg(sides[0], 1, names), _leg(sides[1], -1, names)] + chain)

    def rename(node):
        n, off, kids = node
        return (prefix + n, off, [rename(c) for c in kids])

    return rename(root)


def _bvh_text(root: tuple, frames: int = 24, fps: float = 30.0) -> str:
    lines, joints = ["HIERARCHY"], []

    def emit(node, depth, is_root=False):
        name, off, kids = node
        ind = " " * depth
        lines.append(f"{ind}{'ROOT' if is_root else 'JOINT'} {name}")
        lines.append(ind + "{")
        lines.append(f"{ind} OFFSET {off[0]:g} {off[1]:g} {off[2]:g}")
        ch = (
            "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            if is_root
            else "3 Zrotation Xrotation Yrotation"
        )
        lines.append(f"{ind} CHANNELS {ch}")
        joints.append(name)
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.append(f"{ind} End Site {{ OFFSET 0 0 4 }}")
        lines.append(ind + "}")

    emit(root, 0, True)
    n_ch = 6 + 3 * (len(joints) - 1)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps:.6f}"]
    t = np.arange(frames) / fps
    for k in range(frames):
        r = np.zeros(n_ch)
        r[:3] = [0.0, 95.0, 60.0 * t[k]]  # walking forward (+z) at 0.6 m/s
        swing = 25.0 * np.sin(2 * np.pi * t[k])
        for j, name in enumerate(joints[1:]):
            if name.endswith(("LeftUpLeg", "L Thigh")):
                r[6 + 3 * j + 1] = swing  # X rotation: hip flexion
            elif name.endswith(("RightUpLeg", "R Thigh")):
                r[6 + 3 * j + 1] = -swing
        lines.append(" ".join(f"{v:.4f}" for v in r))
    return "\n".join(lines) + "\n"


CMU_NAMES = dict(
    hips="Hips",
    up="{}UpLeg",
    leg="{}Leg",
    foot="{}Foot",
    toe="{}ToeBase",
    neck="Neck",
    head="Head",
    collar="{}Shoulder",
    arm="{}Arm",
    fore="{}ForeArm",
    hand="{}Hand",
)


def _write(tmp_path, name: str, text: str, bom: bool = False):
    p = tmp_path / name
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8"))
    return p


def _check_walk(hm, g1):
    n = hm.joint_names
    P = hm.joint_pos_m
    assert 0.7 < np.median(P[:, n.index("pelvis"), 2]) < 1.1
    assert P[0, n.index("left_hip"), 0] > P[0, n.index("right_hip"), 0]  # BVH +x (left) stays +x
    motion, rep = retarget(hm, g1)
    assert rep["joint_limit_violations"] == 0 and rep["flips"] == 0
    assert rep["keypoint_error_mean_m"] < 0.08


def test_mixamo_rig_is_mapped(tmp_path, g1):
    root = _rig("mixamorig:", ["Spine", "Spine1", "Spine2"], CMU_NAMES)
    hm = read_source(_write(tmp_path, "mixamo_walk.bvh", _bvh_text(root)))[0]
    ing = hm.metadata["ingest"]
    assert ing["bvh_family"] == "mixamo" and ing["unit"] == "cm"
    assert "mixamorig:LeftToeBase" in ing["bvh_joints"] and "left_foot" in hm.joint_names and "spine3" in hm.joint_names
    _check_walk(hm, g1)


def test_single_spine_rig_is_mapped_and_retargeted(tmp_path, g1):
    root = _rig("", ["Spine"], CMU_NAMES)
    hm = read_source(_write(tmp_path, "one_spine.bvh", _bvh_text(root)))[0]
    assert [j for j in hm.joint_names if j.startswith("spine")] == ["spine1"]
    _check_walk(hm, g1)  # the torso target uses spine1 where the rig has no spine3


def test_prefixed_humanik_rig_is_mapped(tmp_path, g1):
    """MotionBuilder HumanIK names with a character prefix (``Character1_LeftUpLeg``)."""
    root = _rig("Character1_", ["Spine", "Spine1", "Spine2"], CMU_NAMES)
    hm = read_source(_write(tmp_path, "hik_walk.bvh", _bvh_text(root)))[0]
    assert "Character1_LeftForeArm" in hm.metadata["ingest"]["bvh_joints"]
    _check_walk(hm, g1)


def test_biped_rig_is_mapped(tmp_path, g1):
    """3ds Max Biped names (``Bip01 L Thigh``, ``Bip01 R Forearm``, ...)."""
    names = dict(
        hips="Pelvis",
        up="{} Thigh",
        leg="{} Calf",
        foot="{} Foot",
        toe="{} Toe0",
        neck="Neck",
        head="Head",
        collar="{} Clavicle",
        arm="{} UpperArm",
        fore="{} Forearm",
        hand="{} Hand",
    )
    root = _rig("Bip01 ", ["Spine", "Spine1"], names, sides=("L", "R"))
    hm = read_source(_write(tmp_path, "biped_walk.bvh", _bvh_text(root)))[0]  # names with spaces
    assert hm.metadata["ingest"]["bvh_family"] == "biped"
    assert "spine3" not in hm.joint_names and "spine2" in hm.joint_names
    _check_walk(hm, g1)


def test_bvh_with_utf8_bom_is_read(tmp_path):
    root = _rig("", ["Spine", "Spine1", "Spine2"], CMU_NAMES)
    text = _bvh_text(root, frames=5)
    a = read_source(_write(tmp_path, "plain.bvh", text))[0]
    b = read_source(_write(tmp_path, "bom.bvh", text, bom=True))[0]
    np.testing.assert_array_equal(a.joint_pos_m, b.joint_pos_m)


def test_unmappable_rig_names_the_missing_source_joint(tmp_path):
    names = dict(CMU_NAMES, fore="{}LowerArm")  # no ForeArm joint in any family
    root = _rig("", ["Spine", "Spine1", "Spine2"], names)
    with pytest.raises(InputError) as ei:
        read_source(_write(tmp_path, "odd.bvh", _bvh_text(root, frames=3)))
    msg = str(ei.value)
    assert "odd.bvh" in msg and "'LeftForeArm'" in msg and "'RightForeArm'" in msg and "left_elbow" in msg


def test_joint_names_match_across_prefix_case_and_separators():
    from wmlabel.ingest.bvh import normalise_name

    assert normalise_name("mixamorig:LeftUpLeg") == normalise_name("left_up_leg") == normalise_name("LeftUpLeg")
    assert normalise_name("rig|Hips") == "hips"
    assert normalise_name("LeftLeg") != normalise_name("LeftUpLeg")


def test_exact_names_win_over_prefixed_ones():
    """CMU's ``lowerneck`` ends in "neck" but its ``Neck`` is the neck; a prefixed name fills only what
    no exact name maps."""
    from wmlabel.ingest.bvh import family_table

    names = ["Hips", "lowerneck", "Neck", "Head", "Character1_LeftUpLeg"]
    t = family_table("cmu_asf", names)
    assert t["Neck"] == "neck" and "lowerneck" not in t
    assert family_table("lafan1", names)["Character1_LeftUpLeg"] == "left_hip"
