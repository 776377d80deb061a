"""Ingest: skeleton FK conventions, the smplx path, each reader on real samples, error paths."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from conftest import shared_file

from wmlabel.errors import InputError
from wmlabel.ingest import read_source
from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS, human_motion_from_smpl, neutral_skeleton, smpl_fk
from wmlabel.log import WeightlessWarning


def test_neutral_skeleton_scales_with_height():
    a, b = neutral_skeleton(), neutral_skeleton(1.87)
    assert len(SMPL_JOINT_NAMES) == 24 and len(SMPL_PARENTS) == 24
    assert b.height_m == pytest.approx(1.87)
    np.testing.assert_allclose(b.rest_joints_m, a.rest_joints_m * 1.87 / a.height_m)


def test_fk_pelvis_is_rest_plus_transl_and_root_turns_about_pelvis():
    sk = neutral_skeleton()
    rng = np.random.default_rng(0)
    go = rng.normal(size=(5, 3))
    tr = rng.normal(size=(5, 3))
    pos, quat = smpl_fk(go, np.zeros((5, 21, 3)), tr, sk)
    np.testing.assert_allclose(pos[:, 0], sk.rest_joints_m[0] + tr, atol=1e-12)
    # zero pose: joints are the rest joints shifted by transl
    pos0, q0 = smpl_fk(np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)), sk)
    np.testing.assert_allclose(pos0[0], sk.rest_joints_m, atol=1e-12)
    np.testing.assert_allclose(np.abs(q0[0, :, 0]), 1.0)
    # bone lengths are preserved under any pose
    for j, p in enumerate(SMPL_PARENTS[1:], start=1):
        np.testing.assert_allclose(
            np.linalg.norm(pos[:, j] - pos[:, p], axis=-1), np.linalg.norm(sk.offsets_m[j]), atol=1e-9
        )


def _synthetic_smpl(tmp_path, rng):
    """A tiny fake SMPL model file (SMPL vertex count, random geometry) in smplx's pickle layout."""
    V = 6890  # smplx picks extra joints at fixed SMPL vertex ids
    v_template = rng.normal(scale=0.3, size=(V, 3))
    J_reg = rng.random((24, V)) ** 8
    J_reg /= J_reg.sum(axis=1, keepdims=True)
    weights = rng.random((V, 24))
    weights /= weights.sum(axis=1, keepdims=True)
    kintree = np.array([[4294967295] + list(SMPL_PARENTS[1:]), list(range(24))], dtype=np.int64)
    data = {
        "v_template": v_template,
        "shapedirs": rng.normal(scale=0.02, size=(V, 3, 10)),
        "posedirs": np.zeros((V, 3, 207)),
        "J_regressor": J_reg,
        "kintree_table": kintree,
        "weights": weights,
        "f": np.zeros((1, 3), dtype=np.int64),
    }
    d = tmp_path / "smpl"
    d.mkdir()
    with open(d / "SMPL_NEUTRAL.pkl", "wb") as f:
        pickle.dump(data, f)
    return tmp_path


def test_smplx_path_agrees_with_smplx_forward(tmp_path):
    torch = pytest.importorskip("torch")
    import smplx

    from wmlabel.ingest.bodymodel import skeleton_from_body_model

    rng = np.random.default_rng(1)
    root = _synthetic_smpl(tmp_path, rng)
    betas = rng.normal(size=10)
    sk = skeleton_from_body_model(root, "smpl", "neutral", betas)
    T = 4
    go, bp, tr = rng.normal(size=(T, 3)), rng.normal(scale=0.4, size=(T, 69)), rng.normal(size=(T, 3))
    model = smplx.create(str(root / "smpl" / "SMPL_NEUTRAL.pkl"), model_type="smpl", num_betas=10)
    with torch.no_grad():
        o = model(
            betas=torch.tensor(betas[None], dtype=torch.float32).repeat(T, 1),
            global_orient=torch.tensor(go, dtype=torch.float32),
            body_pose=torch.tensor(bp, dtype=torch.float32),
            transl=torch.tensor(tr, dtype=torch.float32),
        )
    pos, _ = smpl_fk(go, bp, tr, sk)
    np.testing.assert_allclose(pos, o.joints[:, :24].numpy(), atol=2e-5)
    assert sk.source.startswith("smplx:")


def test_amass_sample_upright_on_floor():
    hm = read_source(shared_file("amass_dmpl_sample.npz"))[0]
    assert hm.joint_pos_m.shape == (235, 24, 3) and hm.fps == pytest.approx(120.0, abs=1e-3)
    _assert_upright(hm)


def test_gvhmr_sample_y_up_turned_to_z_up_and_grounded():
    hm = read_source(shared_file("gvhmr_tennis_hmr4d_results.pt"))[0]
    assert hm.joint_pos_m.shape == (312, 24, 3) and hm.fps == 30.0
    _assert_upright(hm)
    assert abs(hm.metadata["ingest"]["floor_shift_m"]) > 0.05  # the unknown floor height was found and removed


def test_cmu_bvh_sample_units_family_upright():
    hm = read_source(shared_file("cmu_131_01.bvh"))[0]
    assert hm.num_frames == 994 and hm.fps == 120.0
    assert hm.metadata["ingest"]["bvh_family"] == "cmu_asf" and hm.metadata["ingest"]["unit"] == "cmu_asf"
    assert 1.5 < hm.subject_height_m < 2.0
    _assert_upright(hm)


def _assert_upright(hm):
    n = hm.joint_names
    P = hm.joint_pos_m
    head, pelvis = P[:, n.index("head"), 2], P[:, n.index("pelvis"), 2]
    feet = P[:, [n.index("left_foot"), n.index("right_foot")], 2]
    assert np.median(head - pelvis) > 0.3  # +z is up
    assert 0.7 < np.median(pelvis) < 1.1
    assert -0.02 < feet.min() < 0.06  # feet reach the floor at z = 0, not below
    # pelvis frame: local z points up
    from wmlabel import rotations as rot

    up = rot.quat_rotate(hm.joint_quat_wxyz[:, 0], np.array([0.0, 0.0, 1.0]))
    assert np.median(up[:, 2]) > 0.9


BVH_LAFAN = """HIERARCHY
ROOT Hips
{
 OFFSET 0 0 0
 CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
 JOINT LeftUpLeg { OFFSET 10 -8 0 CHANNELS 3 Zrotation Yrotation Xrotation
  JOINT LeftLeg { OFFSET 0 -42 0 CHANNELS 3 Zrotation Yrotation Xrotation
   JOINT LeftFoot { OFFSET 0 -42 0 CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT LeftToe { OFFSET 0 -5 12 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET 0 0 4 } } } } }
 JOINT RightUpLeg { OFFSET -10 -8 0 CHANNELS 3 Zrotation Yrotation Xrotation
  JOINT RightLeg { OFFSET 0 -42 0 CHANNELS 3 Zrotation Yrotation Xrotation
   JOINT RightFoot { OFFSET 0 -42 0 CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT RightToe { OFFSET 0 -5 12 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET 0 0 4 } } } } }
 JOINT Spine { OFFSET 0 10 0 CHANNELS 3 Zrotation Yrotation Xrotation
  JOINT Spine1 { OFFSET 0 12 0 CHANNELS 3 Zrotation Yrotation Xrotation
   JOINT Spine2 { OFFSET 0 12 0 CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT Neck { OFFSET 0 18 0 CHANNELS 3 Zrotation Yrotation Xrotation
     JOINT Head { OFFSET 0 10 0 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET 0 10 0 } } }
    JOINT LeftShoulder { OFFSET 5 15 0 CHANNELS 3 Zrotation Yrotation Xrotation
     JOINT LeftArm { OFFSET 12 0 0 CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT LeftForeArm { OFFSET 26 0 0 CHANNELS 3 Zrotation Yrotation Xrotation
       JOINT LeftHand { OFFSET 25 0 0 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET 8 0 0 } } } } }
    JOINT RightShoulder { OFFSET -5 15 0 CHANNELS 3 Zrotation Yrotation Xrotation
     JOINT RightArm { OFFSET -12 0 0 CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT RightForeArm { OFFSET -26 0 0 CHANNELS 3 Zrotation Yrotation Xrotation
       JOINT RightHand { OFFSET -25 0 0 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET -8 0 0 } } } }
       } } } }
}
MOTION
Frames: 3
Frame Time: 0.033333
"""


def test_lafan_style_bvh_cm_units_and_z_up(tmp_path):
    n_ch = 6 + 3 * 21
    rows = []
    for k in range(3):
        r = np.zeros(n_ch)
        r[:3] = [k * 2.0, 95.0, 0.0]
        rows.append(" ".join(f"{v:g}" for v in r))
    p = tmp_path / "walk_lafan.bvh"
    p.write_text(BVH_LAFAN + "\n".join(rows) + "\n")
    hm = read_source(p)[0]
    assert hm.metadata["ingest"]["bvh_family"] == "lafan1" and hm.metadata["ingest"]["unit"] == "cm"
    assert hm.fps == 30.0 and hm.num_frames == 3
    n = hm.joint_names
    assert hm.joint_pos_m[0, n.index("head"), 2] > hm.joint_pos_m[0, n.index("pelvis"), 2] + 0.3
    # BVH +x (the subject's left) stays +x; BVH +z (forward) becomes world -y
    assert hm.joint_pos_m[0, n.index("left_hip"), 0] > hm.joint_pos_m[0, n.index("right_hip"), 0]
    assert hm.joint_pos_m[0, n.index("left_foot"), 1] < hm.joint_pos_m[0, n.index("left_ankle"), 1]
    np.testing.assert_allclose(hm.joint_pos_m[2, 0, 0] - hm.joint_pos_m[0, 0, 0], 0.04, atol=1e-9)


@pytest.mark.parametrize(
    "name,content",
    [("bad.npz", b"not a zip"), ("bad.pt", b"\x00garbage"), ("bad.bvh", b"HIERARCHY\nROOT Hips {"), ("bad.xyz", b"?")],
)
def test_corrupt_files_raise_input_error_naming_file(tmp_path, name, content):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(InputError) as ei:
        read_source(p)
    assert name in str(ei.value)


def test_stagei_file_refused(tmp_path):
    p = tmp_path / "subject_stagei.npz"
    np.savez(p, betas=np.zeros(16), gender="male")
    with pytest.raises(InputError, match="stagei"):
        read_source(p)


def test_amass_smplx_layout_and_height_override(tmp_path):
    T = 6
    p = tmp_path / "clip_stageii.npz"
    root = np.tile([np.pi / 2, 0, 0], (T, 1))  # SMPL y-up turned to AMASS z-up
    np.savez(
        p,
        pose_body=np.zeros((T, 63)),
        root_orient=root,
        trans=np.tile([0, 0, 0.9], (T, 1)),
        betas=np.zeros(16),
        gender="female",
        mocap_frame_rate=60.0,
    )
    hm = read_source(p, height_m=1.5)[0]
    assert hm.fps == 60.0 and hm.subject_height_m == pytest.approx(1.5)
    n = hm.joint_names
    assert hm.joint_pos_m[0, n.index("head"), 2] > 1.0 * 1.5 / 1.7
    assert 0.04 < hm.joint_pos_m[:, n.index("left_ankle"), 2].min() < 0.1  # floor found under the soles


def test_amass_warnings_go_through_the_warnings_channel(tmp_path):
    """No body model: the neutral skeleton is announced once per process; a gender stored as a Python object is
    not unpickled (read as neutral) and an unused object field is left unread, each named for every file."""
    T = 4
    p = tmp_path / "obj_stageii.npz"
    np.savez(
        p,
        pose_body=np.zeros((T, 63)),
        root_orient=np.zeros((T, 3)),
        trans=np.tile([0, 0, 0.9], (T, 1)),
        gender=np.array("female", dtype=object),
        markers_latent_vids=np.array([{"a": 1}], dtype=object),
        mocap_frame_rate=30.0,
    )
    with pytest.warns(WeightlessWarning) as rec:
        hm = read_source(p, height_m=1.63)[0]  # a stature no other test uses: its notice is new to this process
    text = [str(r.message) for r in rec]
    assert any(t.startswith(f"{p}: 'gender' is stored as a Python object") for t in text)
    assert any(t == f"{p}: field(s) ['markers_latent_vids'] hold Python objects; not unpickled, not used" for t in text)
    assert any(t.startswith("no --body-model-dir: using the neutral SMPL skeleton scaled to 1.63 m") for t in text)
    assert hm.metadata["ingest"]["gender"] == "neutral"
    with warnings.catch_warnings(record=True) as caught:  # even with every warning shown, the notice is not repeated
        warnings.simplefilter("always")
        read_source(p, height_m=1.63)
    again = [str(w.message) for w in caught]
    assert len(again) == 2 and not any("neutral SMPL skeleton" in t for t in again)
    assert all(issubclass(w.category, WeightlessWarning) for w in caught)


def test_human_motion_from_smpl_y_up_floor():
    T = 3
    hm = human_motion_from_smpl(
        np.zeros((T, 3)), np.zeros((T, 21, 3)), np.tile([0, 1.5, 0], (T, 1)), 30, "x", y_up=True
    )
    assert hm.joint_pos_m[..., 2].min() > -0.03
    assert hm.joint_pos_m[0, hm.joint_index("head"), 2] > 1.3


def test_bvh_euler_matches_scipy_intrinsic():
    from scipy.spatial.transform import Rotation

    from wmlabel.ingest.bvh import _euler_intrinsic

    a = np.random.default_rng(0).uniform(-3, 3, (7, 3))
    for axes in ("ZYX", "ZXY", "XYZ", "YXZ"):
        np.testing.assert_allclose(_euler_intrinsic(axes, a), Rotation.from_euler(axes, a).as_matrix(), atol=1e-12)


def test_body_model_pickle_with_sparse_regressor_and_npz_with_objects(tmp_path):
    """The layouts real model files have: a scipy CSC J_regressor in a protocol-2 pickle (SMPL .pkl),
    an .npz with object fields beside the arrays (SMPL-X's joint2num); both give the same skeleton."""
    import scipy.sparse

    from wmlabel.ingest.bodymodel import skeleton_from_body_model

    rng = np.random.default_rng(3)
    (tmp_path / "dense").mkdir()
    root = _synthetic_smpl(tmp_path / "dense", rng)
    with open(root / "smpl" / "SMPL_NEUTRAL.pkl", "rb") as f:
        data = pickle.load(f)
    data["J_regressor"] = np.where(data["J_regressor"] > 1e-4, data["J_regressor"], 0.0)  # sparse, as real ones
    with open(root / "smpl" / "SMPL_NEUTRAL.pkl", "wb") as f:
        pickle.dump(data, f)
    betas = rng.normal(size=10)
    ref = skeleton_from_body_model(root, "smpl", "neutral", betas)
    data["J_regressor"] = scipy.sparse.csc_matrix(data["J_regressor"])
    sparse_dir = tmp_path / "sparse" / "smpl"
    sparse_dir.mkdir(parents=True)
    with open(sparse_dir / "SMPL_NEUTRAL.pkl", "wb") as f:
        pickle.dump(data, f, protocol=2)
    sk = skeleton_from_body_model(sparse_dir.parent, "smpl", "neutral", betas)
    np.testing.assert_allclose(sk.rest_joints_m, ref.rest_joints_m, atol=1e-12)
    npz_dir = tmp_path / "npz" / "smpl"
    npz_dir.mkdir(parents=True)
    dense = {k: v for k, v in data.items() if k != "J_regressor"}
    np.savez(
        npz_dir / "SMPL_NEUTRAL.npz", J_regressor=data["J_regressor"].toarray(), joint2num=np.array({"a": 1}), **dense
    )
    sk_npz = skeleton_from_body_model(npz_dir.parent, "smpl", "neutral", betas)
    np.testing.assert_allclose(sk_npz.rest_joints_m, sk.rest_joints_m, atol=1e-12)
    assert sk_npz.height_m == pytest.approx(sk.height_m)
