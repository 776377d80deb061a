"""Retarget: scale logic, limits, heading initialisation, ground, resampling, the CLI batch path."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from wmlabel.ingest.skeleton import human_motion_from_smpl, neutral_skeleton
from wmlabel.retarget import default_config, retarget
from wmlabel.retarget.resample import resample_human
from wmlabel.retarget.targets import scale_positions


def _walk(T=40, fps=30.0, yaw=0.0, height=1.7, swing=0.35):
    """A synthetic SMPL clip: legs swinging, walking along its heading, turned by ``yaw``."""
    t = np.arange(T) / fps
    bp = np.zeros((T, 21, 3))
    bp[:, 0, 0] = swing * np.sin(2 * np.pi * t)  # left hip flexion
    bp[:, 1, 0] = -swing * np.sin(2 * np.pi * t)
    bp[:, 3, 0] = 0.3 * np.clip(np.sin(2 * np.pi * t), 0, None)  # knee
    from scipy.spatial.transform import Rotation as R

    go = (R.from_euler("z", yaw) * R.from_euler("x", np.pi / 2)).as_rotvec()
    fwd = R.from_euler("z", yaw).apply([0, -1, 0])  # SMPL +z (forward) → world −y after the x turn
    tr = np.outer(t * 0.6, fwd) + np.array([0, 0, 0.92])
    return human_motion_from_smpl(np.tile(go, (T, 1)), bp, tr, fps, "walk", neutral_skeleton(height))


def test_scale_positions_bone_lengths(g1):
    cfg = default_config(g1)
    hm = _walk(T=3, height=1.9)
    S, sc = scale_positions(hm, cfg)
    g = cfg.reference_height_m / 1.9
    assert sc["global_g"] == pytest.approx(g)
    n = hm.joint_names
    for j in ("left_knee", "left_elbow", "spine3"):
        p = hm.joint_parents[n.index(j)]
        human_len = np.linalg.norm(hm.joint_pos_m[:, n.index(j)] - hm.joint_pos_m[:, p], axis=-1)
        robot_len = np.linalg.norm(S[:, n.index(j)] - S[:, p], axis=-1)
        np.testing.assert_allclose(robot_len, human_len * cfg.bone_scale(j) * g, rtol=1e-9)
    np.testing.assert_allclose(S[:, 0, 2], hm.joint_pos_m[:, 0, 2] * cfg.root_z * g)


@pytest.mark.parametrize("yaw", [0.0, np.pi])  # facing away from the robot's +x must not break the solve
def test_retarget_limits_ground_heading(g1, yaw):
    hm = _walk(yaw=yaw)
    motion, rep = retarget(hm, g1)
    lo, hi = g1.joint_limits_rad.T
    assert np.all(motion.dof_pos_rad >= lo - 1e-9) and np.all(motion.dof_pos_rad <= hi + 1e-9)
    dq = np.abs(np.diff(motion.dof_pos_rad, axis=0)) * motion.fps
    assert np.all(dq <= g1.velocity_limit_rad_s * (1 + 1e-6))
    assert rep["joint_limit_violations"] == 0 and rep["velocity_limit_violations"] == 0
    assert rep["keypoint_error_mean_m"] < 0.08
    assert rep["ground_penetration_max_m"] < 0.02
    assert rep["stance_sole_height_mean_m"] is not None and abs(rep["stance_sole_height_mean_m"]) < 0.02
    from wmlabel import rotations as rot

    heading = rot.yaw_of(motion.root_quat_wxyz)
    human_heading = yaw - np.pi / 2  # SMPL forward after the AMASS turn is world −y, turned by yaw
    assert abs(np.angle(np.exp(1j * (np.median(heading) - human_heading)))) < 0.3
    md = motion.metadata["retarget"]
    assert (
        md["subject_height_m"] == pytest.approx(1.7)
        and "bones" in md["scale"]
        and len(rep["keypoint_error_per_frame_m"]) == motion.num_frames
    )


def test_resample_keeps_span_and_every_frame(g1):
    hm = _walk(T=121, fps=120.0)
    r = resample_human(hm, 50.0)
    assert r.num_frames == 51 and r.fps == 50.0
    np.testing.assert_allclose(r.joint_pos_m[-1], hm.joint_pos_m[-1], atol=1e-9)
    np.testing.assert_allclose(r.joint_pos_m[10], hm.joint_pos_m[24], atol=1e-9)  # 0.2 s
    motion, _ = retarget(hm, g1, fps=50.0)
    assert motion.num_frames == 51 and motion.fps == 50.0


def test_cli_batch_skips_bad_file(tmp_path):
    from typer.testing import CliRunner

    from wmlabel.cli import app
    from wmlabel.motion import load_robot_motion, save_human_motion

    good = tmp_path / "in" / "good.parquet"
    good.parent.mkdir()
    save_human_motion(_walk(T=15), good)
    (tmp_path / "in" / "broken.npz").write_bytes(b"junk")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["retarget", str(tmp_path / "in"), "--out", str(out), "--fps", "30"])
    assert res.exit_code == 1
    assert "broken.npz" in res.output
    files = sorted(p.name for p in out.glob("*.parquet"))
    assert files == ["walk.parquet"]
    m = load_robot_motion(out / "walk.parquet")
    assert m.joint_names == list(m.metadata["joint_names"]) and m.metadata["stage_history"][-1]["stage"] == "retarget"
    rep = json.loads((out / "_reports" / "walk.retarget.json").read_text())
    assert len(rep["keypoint_error_per_frame_m"]) == m.num_frames


@pytest.mark.parametrize("name", ["amass_dmpl_sample.npz", "gvhmr_tennis_hmr4d_results.pt"])
def test_real_samples_soles_on_floor_in_stance(g1, name):
    from conftest import shared_file

    from wmlabel.ingest import read_source

    hm = read_source(shared_file(name))[0]
    motion, rep = retarget(hm, g1)
    assert rep["joint_limit_violations"] == 0 and rep["velocity_limit_violations"] == 0
    assert rep["stance_frames_frac"] > 0.2
    assert 0.0 <= rep["stance_sole_height_mean_m"] < 0.01  # soles stand on the floor in stance ...
    assert rep["stance_sole_tilt_mean_deg"] < 3.0  # ... flat ...
    assert rep["ground_penetration_max_m"] < 0.01  # ... and never below it
    assert rep["keypoint_error_mean_m"] < 0.06


def test_foot_lock_holds_stance_runs_and_stays_continuous():
    from wmlabel.retarget.targets import lock_stance_xy

    T = 30
    xy = np.stack([np.linspace(0, 1.5, T), 0.02 * np.sin(np.arange(T))], axis=1)
    stance = np.zeros(T, bool)
    stance[3:10] = stance[18:25] = True
    out = lock_stance_xy(xy, stance)
    for a, b in ((3, 10), (18, 25)):
        np.testing.assert_allclose(out[a:b], np.tile(xy[a:b].mean(axis=0), (b - a, 1)))
    assert np.abs(np.diff(out, axis=0)).max() < 2 * np.abs(np.diff(xy, axis=0)).max() + 0.1  # no jump at run ends
    np.testing.assert_allclose(lock_stance_xy(xy, np.zeros(T, bool)), xy)


def test_contact_state_has_hysteresis_and_a_minimum_duration():
    from wmlabel.geometry import hysteresis, min_duration, runs_of_true

    h = np.array([0.10, 0.05, 0.07, 0.05, 0.08, 0.10, 0.05, 0.10, 0.10])  # sole height chattering about 0.06
    on, off = h < 0.06, h > 0.09
    state = hysteresis(on, off)
    # a plain threshold would switch 5 times; with hysteresis the foot lands once and lifts once
    assert state.tolist() == [False, True, True, True, True, False, True, False, False]
    assert runs_of_true(state) == [(1, 5), (6, 7)]
    assert runs_of_true(min_duration(state, 2)) == [(1, 7)]  # the 1-frame lift at 5 is filled
    lone = np.array([0, 1, 1, 1, 1, 0, 0, 0, 1, 0, 0], bool)
    assert runs_of_true(min_duration(lone, 3)) == [(1, 5)]  # the 1-frame contact at 8 is dropped
    gap = np.array([1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0], bool)
    assert runs_of_true(min_duration(gap, 2)) == [(0, 7)]  # a 1-frame lift inside a contact is filled


def test_contact_weight_ramps_instead_of_switching():
    from wmlabel.retarget.targets import stance_weight

    st = np.zeros((60, 2), bool)
    st[30:, 0] = True
    w = stance_weight(st, 60.0, 0.1)
    assert w[0, 0] == 0.0 and w[-1, 0] == 1.0
    assert np.abs(np.diff(w[:, 0])).max() <= 1.0 / 7 + 1e-9  # 7 frames of ramp, never a one-frame switch
    assert np.all(w[:, 1] == 0.0)


def test_foot_frame_target_cannot_jump_on_a_toe_glitch(g1):
    from wmlabel.motion import HumanMotion
    from wmlabel.retarget.quality import sole_points_local
    from wmlabel.retarget.targets import build_targets

    cfg = default_config(g1)
    hm = _walk(T=90, fps=30.0)
    P = hm.joint_pos_m.copy()
    toe = hm.joint_names.index("left_foot")
    P[40:42, toe] += [0.0, 0.10, 0.08]  # the toe keypoint thrown 13 cm for two frames
    bad = HumanMotion(
        "glitch", hm.fps, hm.joint_names, hm.joint_parents, P, hm.joint_quat_wxyz, hm.subject_height_m, hm.metadata
    )
    b = next(i for i, bt in enumerate(cfg.bodies) if bt.frame == "left_foot")
    R_clean = build_targets(hm, cfg, sole_points_local(g1)).rot[:, b]
    R_bad = build_targets(bad, cfg, sole_points_local(g1)).rot[:, b]
    from scipy.spatial.transform import Rotation

    diff = Rotation.from_matrix(np.swapaxes(R_clean, 1, 2) @ R_bad).magnitude()
    raw = dataclasses.replace(cfg, keypoint_median_s=0.0, foot_turn_rate_max_rad_s=1e6)
    R_raw = build_targets(bad, raw, sole_points_local(g1)).rot[:, b]
    R_raw_clean = build_targets(hm, raw, sole_points_local(g1)).rot[:, b]
    diff_raw = Rotation.from_matrix(np.swapaxes(R_raw_clean, 1, 2) @ R_raw).magnitude()
    assert diff_raw.max() > 0.4  # unfiltered, the glitch turns the foot target by tens of degrees
    assert diff.max() < 0.15 and diff.max() < 0.3 * diff_raw.max()
    step = Rotation.from_matrix(np.swapaxes(R_bad[:-1], 1, 2) @ R_bad[1:]).magnitude()
    assert step.max() <= cfg.foot_turn_rate_max_rad_s / hm.fps + 1e-9


def test_rate_limited_rotation_track_follows_scipy_geodesics():
    from scipy.spatial.transform import Rotation

    from wmlabel.rotations import rate_limit_matrices, smooth_matrices

    R = Rotation.from_rotvec(
        np.outer(np.r_[np.zeros(5), np.full(10, 1.2)], [0.0, 0.0, 1.0])
    ).as_matrix()  # a 1.2 rad jump
    out = Rotation.from_matrix(rate_limit_matrices(R, 0.25))
    ang = out.as_rotvec()[:, 2]
    np.testing.assert_allclose(ang[:5], 0.0, atol=1e-12)
    np.testing.assert_allclose(ang[5:10], [0.25, 0.5, 0.75, 1.0, 1.2], atol=1e-9)  # geodesic steps, then caught up
    np.testing.assert_allclose(ang[10:], 1.2, atol=1e-9)
    # smoothing a constant-rate turn about one axis keeps it on that axis and keeps the inner frames
    turn = Rotation.from_rotvec(np.outer(np.linspace(0, 3.0, 40), [0.0, 1.0, 0.0]))
    sm = Rotation.from_matrix(smooth_matrices(turn.as_matrix(), 2.0))
    assert (sm[5:-5].inv() * turn[5:-5]).magnitude().max() < 1e-3


def test_smoothness_metrics_follow_their_definitions():
    from wmlabel.retarget import metrics as mt

    q = np.zeros((6, 2))
    q[3, 0] = 0.4  # one spike: 2nd differences 0.4, 0.8, 0.4 at frames 2, 3, 4
    assert mt.jitter_rad_frame2(q) == pytest.approx((0.4 + 0.8 + 0.4) / (4 * 2))
    assert mt.flip_frames(q).tolist() == [False, False, True, True, True, False]
    p = np.zeros((5, 3))
    p[:, 0] = [0.0, 0.1, 0.2, 0.3, 0.4]
    p[:, 2] = [0.0, 0.01, 0.05, 0.0, 0.0]  # frames 0, 1, 3, 4 within 2 cm of the lowest
    assert mt.ground_skate_m_s(p, 10.0) == pytest.approx(1.0)  # |Δxy|·fps over frames 1, 3, 4
    assert mt.root_speed_max_m_s(p, 10.0) == pytest.approx(10.0 * np.linalg.norm([0.1, 0, 0.05]))


def test_root_speed_stays_within_its_bound(g1):
    motion, rep = retarget(_walk(T=60, fps=30.0), g1)
    from wmlabel.retarget.quality import sole_points_local
    from wmlabel.retarget.targets import build_targets

    tg = build_targets(_walk(T=60, fps=30.0), default_config(g1), sole_points_local(g1))
    v = np.r_[0.0, np.linalg.norm(np.diff(motion.root_pos_m, axis=0), axis=-1) * motion.fps]
    assert np.all(np.abs(np.diff(motion.root_pos_m, axis=0)) * motion.fps <= tg.root_speed_max_m_s[1:] + 1e-9)
    assert rep["root_speed_max_m_s"] == pytest.approx(v.max())


def test_viewer_marks_jitter_and_flips(g1, tmp_path):
    """`wmlabel view` draws a per-frame jitter series and a flip lane beside the keypoint-error lane."""
    from test_viz import component_at, read_rrd

    from wmlabel.viz.inputs import ClipInputs
    from wmlabel.viz.rerun import write_rrd

    motion, _ = retarget(_walk(T=30, fps=30.0), g1)
    motion.dof_pos_rad[12, 3] += 0.5  # one shaking frame: 2nd differences 0.5, 1.0, 0.5 at 11, 12, 13
    inputs = ClipInputs(
        path=tmp_path / "walk.parquet",
        kind="robot_motion",
        clip_id="walk",
        fps=motion.fps,
        num_frames=motion.num_frames,
        motion=motion,
    )
    ents = read_rrd(write_rrd(inputs, tmp_path / "walk.rrd", g1))
    jit = ents["/timeseries/retarget_jitter/max_second_difference_rad"]
    assert jit["frames"] == set(range(30))
    assert component_at(jit, "Scalars:scalars", 12)[0] == pytest.approx(1.0, abs=0.05)
    lane = ents["/quality/flips"]
    assert component_at(lane, "StateChange:state", 11) == ["flip"] and component_at(lane, "StateChange:state", 14) == [
        "smooth"
    ]


def test_config_rejects_unknown_keys_and_bad_values(g1, tmp_path):
    from wmlabel.errors import InputError

    (tmp_path / "typo.toml").write_text("[solver]\naccel_weigth = 2.0\n")
    with pytest.raises(InputError, match="unknown key 'accel_weigth' in \\[solver\\]"):
        default_config(g1, tmp_path / "typo.toml")
    (tmp_path / "bad.toml").write_text("[ground]\nstance_release_height_m = 0.01\n")  # below the landing height
    with pytest.raises(InputError, match="release"):
        default_config(g1, tmp_path / "bad.toml")
    (tmp_path / "ok.toml").write_text("[targets]\nfoot_turn_rate_max_rad_s = 5.0\n")
    assert default_config(g1, tmp_path / "ok.toml").foot_turn_rate_max_rad_s == 5.0


def test_29dof_profile_retargets_smoothly(g1_29):
    motion, rep = retarget(_walk(T=60, fps=30.0), g1_29)
    assert motion.dof_pos_rad.shape[1] == 29
    assert rep["joint_limit_violations"] == 0 and rep["flips"] == 0 and rep["keypoint_error_mean_m"] < 0.08


def _direct_kinematics(profile, q):
    """Body origins (T, B, 3) and lowest sole heights (T, 2) of ``q`` by a plain mj_kinematics loop, the sole
    points posed in the foot body frame (``sole_points_local``)."""
    import mujoco

    from wmlabel.retarget.quality import sole_points_local

    m, d = profile.model, mujoco.MjData(profile.model)
    feet = [m.body(profile.feet[s].body).id for s in ("left", "right")]
    local = sole_points_local(profile)
    xpos, low = np.zeros((len(q), m.nbody, 3)), np.zeros((len(q), 2))
    for t in range(len(q)):
        d.qpos[:] = q[t]
        mujoco.mj_kinematics(m, d)
        xpos[t] = d.xpos
        for k, s in enumerate(("left", "right")):
            pts, radius = local[s]
            low[t, k] = (d.xpos[feet[k], 2] + pts @ d.xmat[feet[k]].reshape(3, 3)[2]).min() - radius
    return xpos, low


def test_quality_figures_match_a_direct_mj_kinematics_loop(g1):
    """The report's poses and sole heights (one shared replay, world-frame sole capsules) equal a plain
    mj_kinematics loop that poses the foot-frame sole points by the foot bodies."""
    from wmlabel.retarget.quality import replay_with_soles, sole_lowest_z_m, sole_points_local
    from wmlabel.retarget.targets import build_targets

    human = _walk(T=30)
    motion, report = retarget(human, g1)
    q = g1.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    xpos, low = _direct_kinematics(g1, q)
    cfg = default_config(g1)
    pw = np.array([b.w2[0] > 0 for b in cfg.bodies])
    ids = [g1.model.body(b.body).id for b, p in zip(cfg.bodies, pw) if p]
    tg = build_targets(resample_human(human, motion.fps), cfg, sole_points_local(g1))
    err = np.linalg.norm(xpos[:, ids] - tg.pos[:, pw], axis=-1)
    assert report["keypoint_error_mean_m"] == pytest.approx(err.mean(), rel=0, abs=1e-12)
    assert report["ground_penetration_max_m"] == pytest.approx(max(0.0, -low.min()), rel=0, abs=1e-12)
    assert report["stance_sole_height_mean_m"] == pytest.approx(low[tg.stance].mean(), rel=0, abs=1e-12)
    assert report["mean_jitter_rad_frame2"] == report["jitter_rad_frame2"]
    # random joint angles: tilted, twisted feet as well
    lo, hi = g1.joint_limits_rad.T
    q[:, g1.qpos_adr] = np.random.default_rng(3).uniform(lo, hi, size=(len(q), g1.num_dof))
    xpos, low = _direct_kinematics(g1, q)
    rep = replay_with_soles(g1, q)
    np.testing.assert_array_equal(rep.body_pos_m, xpos)
    np.testing.assert_allclose(sole_lowest_z_m(g1, rep), low, rtol=0, atol=1e-12)
    assert np.ptp(low) > 0.05  # the check spans real foot heights, not one resting pose
