"""Training aids and fidelity settings of the tracking environment: gain sets, the motion library, adaptive
start sampling, the assistive-force curriculum, other curricula, and falls judged by the robot."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from conftest import standing_motion
from test_env import make_env, make_labels, quiet_cfg

from wmlabel.errors import InputError
from wmtrain.env import curriculum as cur
from wmtrain.env.config import (
    AssistConfig,
    CurriculumConfig,
    EnvConfig,
    RandomizationConfig,
    StartSamplingConfig,
    TerminationConfig,
)
from wmtrain.env.gains import action_scale, asap_gains, gain_set
from wmtrain.env.start_sampler import StartSampler


def _ref(profile, num_frames=40, scene=None, clip_id="stand", cfg=None):
    from wmtrain.env.reference import reference_from_labels

    cfg = cfg or quiet_cfg()
    m = standing_motion(profile, num_frames, 50.0, clip_id)
    return reference_from_labels(make_labels(profile, motion=m, scene=scene), profile, cfg.control_dt_s)


def _env(profile, refs, cfg, num_envs=2, seed=0):
    from wmtrain.env.vec_env import G1TrackingEnv

    return G1TrackingEnv(refs, cfg, num_envs=num_envs, seed=seed, profile=profile)


# ---------------------------------------------------------------- gain sets


def test_asap_gain_set_is_the_papers_table(g1):
    kp, kd = asap_gains(g1.joint_names)
    j = {n: i for i, n in enumerate(g1.joint_names)}
    expect = {
        "left_hip_pitch": (100, 2),
        "right_hip_roll": (100, 2),
        "left_knee": (150, 4),
        "right_ankle_pitch": (40, 2),
        "waist_yaw": (400, 5),
        "waist_pitch": (400, 5),
        "left_shoulder_pitch": (100, 2),
        "right_shoulder_roll": (100, 2),
        "left_shoulder_yaw": (50, 2),
        "right_elbow": (50, 2),
    }
    for name, (p, d) in expect.items():
        assert (kp[j[name]], kd[j[name]]) == (p, d), name
    # ASAP: flat 0.25 rad; BeyondMimic: 0.25 · effort / Kp with the profile's 10 Hz gains.
    np.testing.assert_allclose(action_scale("asap", 0.25, g1.effort_limit_nm, kp), 0.25)
    kp_bm, kd_bm = gain_set("beyondmimic", g1)
    np.testing.assert_allclose(kp_bm, g1.kp_nm_rad)
    np.testing.assert_allclose(
        action_scale("beyondmimic", 0.25, g1.effort_limit_nm, kp_bm), 0.25 * g1.effort_limit_nm / g1.kp_nm_rad
    )
    kp4, kd4 = gain_set("asap", g1, pd_gain_scale=4.0)
    np.testing.assert_allclose(kp4, 4 * kp)
    np.testing.assert_allclose(kd4, 2 * kd)
    with pytest.raises(InputError, match="gains must be one of"):
        EnvConfig(gains="soft")


def test_environment_writes_the_chosen_gain_set_into_the_servos(g1):
    for name in ("asap", "beyondmimic"):
        env = _env(g1, _ref(g1, 10), quiet_cfg(gains=name, stepping="loop"), num_envs=1)
        kp, _ = gain_set(name, g1)
        act = env.sims[0].act
        np.testing.assert_allclose(env.sims[0].model.actuator_gainprm[act, 0], kp)
        env.close()
    # The gain set is part of the run's configuration (run.json) and survives the round trip.
    d = EnvConfig(gains="beyondmimic").to_dict()
    assert d["gains"] == "beyondmimic" and EnvConfig.from_dict(d).gains == "beyondmimic"
    with pytest.raises(InputError, match="unknown setting"):
        EnvConfig.from_dict({**d, "gain": "asap"})


# ---------------------------------------------------------------- motion library


def test_motion_library_gives_each_environment_its_clip_and_scene(g1):
    from wmlabel.scene import preset

    refs = [_ref(g1, n, preset("chair", seat_height_m=h), f"sit{int(h * 100)}") for n, h in ((30, 0.20), (45, 0.30))]
    env = _env(g1, refs, quiet_cfg(stepping="loop"), num_envs=16, seed=3)
    lib = env.library
    assert lib.num_clips == 2 and env.reference.num_steps == 75 and env.max_episode_length == 45
    assert set(env.clip.tolist()) == {0, 1}  # 16 draws: both clips appear
    seat = env.base_model.geom("scene/seat").id
    for i in range(env.num_envs):
        c = env.clip[i]
        assert env.ref_step[i] == lib.starts[c] and env.ref_last[i] == lib.starts[c] + lib.lengths[c] - 1
        top = env.sims[i].model.geom_pos[seat, 2] + env.sims[i].model.geom_size[seat, 2]
        assert top == pytest.approx((0.20, 0.30)[c])
    # An environment on the short clip times out at its clip's end, not at the library's.
    i = int(np.nonzero(env.clip == 0)[0][0])
    for k in range(29):
        _, _, dones, extras = env.step(torch.zeros(env.num_envs, g1.num_dof))
        if k < 28:
            assert not dones[i]
    assert dones[i] and extras["time_outs"][i]
    env.close()


def test_motion_library_refuses_scenes_of_other_boxes(g1):
    from wmlabel.scene import preset

    with pytest.raises(InputError, match="scene of other boxes"):
        _env(g1, [_ref(g1, 20, preset("chair"), "a"), _ref(g1, 20, preset("bed"), "b")], quiet_cfg(stepping="loop"))


# ---------------------------------------------------------------- adaptive start sampling


def test_adaptive_start_sampler_moves_starts_toward_failures():
    cfg = StartSamplingConfig(
        mode="adaptive", bin_s=0.2, uniform_ratio=0.1, kernel_decay=0.5, kernel_size=3, ema_alpha=0.5
    )
    s = StartSampler(cfg, np.array([101]), 0.02)  # 100 steps = 10 bins of 10 frames
    assert s.num_bins[0] == 10
    np.testing.assert_allclose(s.probabilities(0), 0.1)  # no failure yet: uniform
    s.record_failures(np.zeros(4, int), np.array([75, 72, 79, 10]), np.array([True, True, True, False]))
    # Three falls in bin 7 (count 0.5·3 = 1.5): bins 7, 6, 5 get 1.5·(1, 0.5, 0.25) on top of the 0.01 floor.
    w = np.full(10, 0.01)
    w[[7, 6, 5]] += 1.5 * np.array([1.0, 0.5, 0.25])
    np.testing.assert_allclose(s.probabilities(0), w / w.sum())
    starts = s.sample(np.random.default_rng(0), np.zeros(4000, int))
    assert starts.min() >= 0 and starts.max() <= 99
    frac = np.mean((starts >= 50) & (starts < 80))
    assert frac == pytest.approx(w[5:8].sum() / w.sum(), abs=0.03)
    # The running count decays: batches without falls bring the sampler back toward uniform.
    for _ in range(20):
        s.record_failures(np.zeros(1, int), np.array([5]), np.array([False]))
    assert s.probabilities(0).max() < 0.11


def test_uniform_and_first_frame_start_modes():
    rng = np.random.default_rng(1)
    u = StartSampler(StartSamplingConfig(mode="uniform"), np.array([50, 8]), 0.02)
    st = u.sample(rng, np.array([0] * 500 + [1] * 500))
    assert st[:500].max() == 48 and st[500:].max() == 6 and st.min() == 0
    f = StartSampler(StartSamplingConfig(mode="start"), np.array([50]), 0.02)
    assert not f.sample(rng, np.zeros(10, int)).any()



def test_first_frame_ratio_mixes_first_frame_starts_into_any_mode():
    rng = np.random.default_rng(2)
    m = StartSampler(StartSamplingConfig(mode="uniform", first_frame_ratio=0.4), np.array([101]), 0.02)
    st = m.sample(rng, np.zeros(4000, int))
    assert abs(np.mean(st == 0) - (0.4 + 0.6 / 100)) < 0.03  # 40 % forced, plus uniform's own 1 in 100
    assert st.max() > 90
    with pytest.raises(InputError, match="first_frame_ratio"):
        StartSamplingConfig(first_frame_ratio=1.5)

# ---------------------------------------------------------------- assistance and curricula


def test_assist_fades_to_zero_and_evaluation_never_gets_it(g1):
    a = AssistConfig(enabled=True, hold_progress=0.2, fade_end_progress=0.6)
    assert [cur.assist_scale(a, p) for p in (0.0, 0.2, 0.4, 0.6, 1.0)] == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])
    assert cur.assist_scale(dataclasses.replace(a, enabled=False), 0.0) == 0.0
    # The wrench pulls a sagging, tilted root back toward the reference (force up, torque about −y).
    tilt = np.array([[math.cos(0.05), 0.0, math.sin(0.05), 0.0]])
    w = cur.assist_wrench(
        a,
        1.0,
        np.array([[0.0, 0.0, 0.6]]),
        np.array([[0.0, 0.0, 0.7]]),
        np.zeros((1, 3)),
        tilt,
        np.array([[1.0, 0, 0, 0]]),
        np.zeros((1, 3)),
    )
    assert w[0, 2] == pytest.approx(200.0) and w[0, 4] == pytest.approx(-300.0 * 0.1, rel=1e-3)
    assert (
        cur.assist_wrench(
            a, 0.0, np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 3)), tilt, tilt, np.zeros((1, 3))
        ).any()
        == np.False_
    )

    assert not EnvConfig().with_training_aids(curriculum_steps=10).assist.enabled  # not one of --aids' aids
    cfg = EnvConfig(stepping="loop").with_training_aids(curriculum_steps=10, assist=True)
    assert cfg.start.mode == "adaptive" and cfg.start.first_frame_ratio == 0.5
    env = _env(g1, _ref(g1, 40), cfg, num_envs=2)
    env.qpos[:, 2] -= 0.1  # sagging root: the assist pushes up at progress 0
    assert env._assist_wrench()[:, 2].min() > 100.0
    scales = []
    for _ in range(12):
        env.step(torch.zeros(2, g1.num_dof))
        scales.append(cur.assist_scale(cfg.assist, env.progress))
    assert scales[0] == 1.0 and scales[-1] == 0.0 and np.all(np.diff(scales) <= 0)
    env.close()
    ev = cfg.evaluation()
    assert (
        not ev.assist.enabled
        and ev.curriculum.steps == 0
        and ev.terminations.mode == "robot"
        and not ev.reference_state_init
    )
    env = _env(g1, _ref(g1, 40), ev, num_envs=1)
    env.qpos[:, 2] -= 0.1
    assert not env._assist_wrench().any()
    env.close()


def test_performance_fade_lowers_on_success_holds_or_rises_on_failure_and_reaches_zero():
    a = AssistConfig(enabled=True, fade="performance", success_steps=100, window_episodes=4,
                     success_up=0.75, success_down=0.5, fade_step=0.25, rise_step=0.1)
    f = cur.PerformanceFade(a)
    assert f.scale == 1.0
    f.record(np.array([120, 150, 100]), np.zeros(3, bool))  # 3 < window: no decision yet
    assert f.scale == 1.0
    f.record(np.array([20]), np.array([True]))  # short but reached the clip's end: a success (4/4)
    assert f.scale == pytest.approx(0.75) and f.last_success_frac == 1.0
    f.record(np.array([150, 150, 150, 30]), np.zeros(4, bool))  # 3/4 = success_up: lower
    assert f.scale == pytest.approx(0.5)
    f.record(np.array([150, 150, 30, 30]), np.zeros(4, bool))  # 2/4: between the thresholds, hold
    assert f.scale == pytest.approx(0.5)
    f.record(np.array([150, 30, 30, 30]), np.zeros(4, bool))  # 1/4 < success_down: rise a little
    assert f.scale == pytest.approx(0.6)
    for _ in range(5):
        f.record(np.full(4, 200), np.zeros(4, bool))
    assert f.scale == 0.0  # reaches zero and stays there while episodes succeed
    f.record(np.full(4, 200), np.zeros(4, bool))
    assert f.scale == 0.0
    strict = cur.PerformanceFade(dataclasses.replace(a, time_out_success=False))
    strict.record(np.array([20, 20, 20, 150]), np.array([True, True, True, False]))  # time-outs are not enough
    assert strict.scale == pytest.approx(1.0) and strict.last_success_frac == 0.25
    with pytest.raises(InputError, match="assist.fade"):
        AssistConfig(fade="sometimes")
    with pytest.raises(InputError, match="success_down"):
        AssistConfig(success_up=0.4, success_down=0.6)


def test_performance_fade_in_the_env_follows_falls_and_is_absent_in_evaluation(g1):
    base = EnvConfig(stepping="loop").with_training_aids(curriculum_steps=10_000, assist=True)
    assist = dataclasses.replace(base.assist, fade="performance", success_steps=1_000, window_episodes=2,
                                 fade_step=0.5, rise_step=0.25, success_down=0.5)
    cfg = dataclasses.replace(base, assist=assist)
    env = _env(g1, _ref(g1, 12), cfg, num_envs=2)
    assert env.assist_scale == 1.0
    for _ in range(40):  # 12-frame clip: every episode times out at its end, a success
        env.step(torch.zeros(2, g1.num_dof))
    assert env.assist_scale == 0.0 and env.assist_fade.last_success_frac == 1.0
    env.qpos[:, 2] -= 0.1
    assert not env._assist_wrench().any()  # scale 0: no wrench although progress is still ≈ 0
    assert env.progress < 0.01 and cur.assist_scale(cfg.assist, env.progress) == 1.0  # the time fade would assist
    env.assist_fade.record(np.array([5, 5]), np.zeros(2, bool))  # two falls short of success_steps: rise
    assert env.assist_scale == pytest.approx(0.25)
    env.close()
    ev = _env(g1, _ref(g1, 12), cfg.evaluation(), num_envs=1)
    assert ev.assist_fade is None and ev.assist_scale == 0.0
    ev.qpos[:, 2] -= 0.1
    assert not ev._assist_wrench().any()
    ev.close()


def test_push_randomisation_and_termination_curricula():
    c = CurriculumConfig(steps=100, push_start_scale=0.25, randomization_start_scale=0.0, ramp_end_progress=0.5)
    from wmtrain.env.config import PushConfig, RandomizationConfig

    assert cur.scaled_pushes(PushConfig(), c, 0.0).force_n == pytest.approx((0.0, 15.0))
    assert cur.scaled_pushes(PushConfig(), c, 0.5).force_n == pytest.approx((0.0, 60.0))
    r0 = cur.scaled_randomization(RandomizationConfig(), c, 0.0)
    assert r0.kp_scale == (1.0, 1.0) and r0.com_offset_m == (0.0, 0.0) and r0.action_delay_ms == (5.0, 5.0)
    assert cur.scaled_randomization(RandomizationConfig(), c, 0.25).link_mass_scale == pytest.approx((0.9, 1.1))
    t = TerminationConfig(root_height_error_start_m=0.15, tilt_error_start_rad=0.5, loosen_end_progress=0.5)
    assert cur.termination_thresholds(t, 0.0) == pytest.approx((0.15, 0.5))
    assert cur.termination_thresholds(t, 0.25) == pytest.approx((0.20, 0.65))
    assert cur.termination_thresholds(t, 1.0) == pytest.approx((0.25, 0.8))
    assert cur.progress(c, 30) == 0.3 and cur.progress(CurriculumConfig(), 0) == 1.0
    held = dataclasses.replace(c, ramp_start_progress=0.2, ramp_end_progress=0.6)  # nominal robot until p = 0.2
    assert cur.scaled_randomization(RandomizationConfig(), held, 0.2).kp_scale == (1.0, 1.0)
    assert cur.scaled_randomization(RandomizationConfig(), held, 0.4).kp_scale == pytest.approx((0.875, 1.125))
    assert cur.scaled_pushes(PushConfig(), held, 0.6).force_n == pytest.approx((0.0, 60.0))
    with pytest.raises(InputError, match="ramp_start_progress"):
        CurriculumConfig(ramp_start_progress=0.5, ramp_end_progress=0.5)


def test_residual_actions_target_the_reference_pose(g1):
    from wmtrain.env.reference import reference_from_labels

    m = standing_motion(g1, 20, 50.0)
    m.dof_pos_rad[:, 3] += np.linspace(0.0, 0.5, 20)  # the knee bends along the clip
    ref = reference_from_labels(make_labels(g1, motion=m), g1, 0.02)
    env = _env(g1, ref, quiet_cfg(residual_actions=True, stepping="loop"), num_envs=1)
    env.step(torch.zeros(1, g1.num_dof))
    np.testing.assert_allclose(env.applied_targets[0, -1], ref.dof_pos_rad[0])  # the phase the action was issued at
    a = torch.zeros(1, g1.num_dof)
    a[0, 3] = 1.0
    env.step(a)
    assert env.applied_targets[0, -1, 3] == pytest.approx(ref.dof_pos_rad[1, 3] + env.action_scale[3])
    env.close()



def test_ankle_tilt_feedback_moves_only_the_ankle_pitch_targets_by_the_tilt_error(g1):
    from wmlabel import rotations as rot
    from wmtrain.env.observations import projected_gravity
    from wmtrain.env.reference import reference_from_labels

    ref = reference_from_labels(make_labels(g1, motion=standing_motion(g1, 20, 50.0)), g1, 0.02)
    plain = _env(g1, ref, quiet_cfg(residual_actions=True, stepping="loop"), num_envs=1)
    fed = _env(g1, ref, quiet_cfg(residual_actions=True, stepping="loop", ankle_tilt_feedback=2.5), num_envs=1)
    pitch = rot.quat_from_rotvec(np.array([0.0, 0.1, 0.0]))  # pelvis pitched forward by 0.1 rad
    for env in (plain, fed):
        env.qpos[0, 3:7] = rot.quat_mul(pitch, ref.root_quat_wxyz[0])
    zero = np.zeros((1, g1.num_dof))
    d = fed.issued_targets(zero) - plain.issued_targets(zero)
    tilt = projected_gravity(fed.qpos[:, 3:7])[0, 0] - fed.ref_proj_gravity[0, 0]
    assert tilt == pytest.approx(np.sin(0.1), rel=1e-3)  # forward tilt: gravity leans toward +x in the pelvis
    ankles = [i for i, n in enumerate(g1.joint_names) if "ankle_pitch" in n]
    assert len(ankles) == 2
    np.testing.assert_allclose(d[0, ankles], 2.5 * tilt)
    d[0, ankles] = 0.0
    assert not d.any()
    plain.close()
    fed.close()


@pytest.mark.parametrize("residual,ankle", [(True, 0.0), (False, 2.5), (True, 2.5)])
def test_every_target_term_goes_through_the_action_delay(g1, residual, ankle):
    """Reference feed-forward, ankle law and action: sub-step k of control step t applies the whole target issued
    at step t − ⌊(k − delay)/4⌋ (what the controller sent then), not today's reference or today's tilt."""
    from wmtrain.env.randomization import delayed_action_index
    from wmtrain.env.reference import reference_from_labels

    m = standing_motion(g1, 30, 50.0)
    m.dof_pos_rad[:, 3] += np.linspace(0.0, 0.6, 30)  # the reference knee moves every frame
    ref = reference_from_labels(make_labels(g1, motion=m), g1, 0.02)
    env = _env(g1, ref, quiet_cfg(residual_actions=residual, ankle_tilt_feedback=ankle, stepping="loop"),
               num_envs=4)
    env.domain.delay_steps[:] = [0, 2, 4, 5]
    idx = delayed_action_index(env.domain.delay_steps, env.cfg.decimation)
    rng = np.random.default_rng(0)
    issued = [env.issued_targets(np.zeros((4, g1.num_dof)))] * 2  # what the controller holds before the first action
    ankles = env.ankle_pitch_ids
    moved = 0.0
    for _ in range(5):
        a = rng.normal(0.0, 0.3, (4, g1.num_dof))
        k = np.minimum(env.ref_step, env.ref_last)
        base = ref.dof_pos_rad[k] if residual else env.default_dof
        want = base + env.action_scale * a
        want[:, ankles] += ankle * env.forward_tilt_error()[:, None]  # the law on the state the action was issued in
        issued.append(want)
        env.step(torch.as_tensor(a, dtype=torch.float32))
        for i in range(4):
            for sub in range(env.cfg.decimation):
                np.testing.assert_allclose(env.applied_targets[i, sub], issued[-1 - idx[i, sub]][i], atol=1e-5)
        moved = max(moved, float(np.abs(issued[-1] - issued[-2]).max()))
    assert moved > 0.01  # consecutive targets differ, so a missing delay would fail the comparison
    if ankle:
        assert np.abs(env.forward_tilt_error()).max() > 1e-4  # the ankle term was not zero
    env.close()

# ---------------------------------------------------------------- falls judged by the robot


def _lying(g1, x_m: float, z_m: float) -> np.ndarray:
    """qpos of the robot lying on its back, head toward −x, pelvis at (x, 0, z)."""
    from wmlabel import rotations as rot

    q = rot.quat_from_rotvec(np.array([0.0, -math.pi / 2, 0.0]))
    return np.atleast_2d(g1.qpos_from(np.array([x_m, 0.0, z_m]), q, g1.default_pose_rad))


def test_lying_flat_on_a_flat_bed_after_a_45_degree_reference_is_not_a_fall(g1):
    from wmlabel import rotations as rot
    from wmlabel.scene import preset
    from wmtrain.env.reference import reference_from_labels

    m = standing_motion(g1, 20, 50.0, "lie45")
    m.root_quat_wxyz[:] = rot.quat_from_rotvec(np.array([0.0, -math.pi / 4, 0.0]))  # the trained 45° lie
    m.root_pos_m[:] = [-0.6, 0.0, 0.9]
    ref = reference_from_labels(make_labels(g1, motion=m, scene=preset("bed", incline_deg=0.0)), g1, 0.02)
    train_cfg = quiet_cfg(stepping="loop")
    flat = _lying(g1, -0.9, 0.38)  # torso on the 0° bed (top at 0.30 m), 0.5 m below the reference's pelvis
    for cfg, fell in ((train_cfg.evaluation(), False), (train_cfg, True)):
        env = _env(g1, ref, cfg, num_envs=1)
        env.physics.set_state(np.array([0]), flat, np.zeros((1, env.base_model.nv)))
        env._read_state(np.array([0]))
        assert bool(env._terminated()[0]) is fell  # the tracking threshold fails it, the robot rule does not
        env.close()
    # The same pose on the ground is a fall for the robot rule: torso on the ground, pelvis low.
    env = _env(g1, _ref(g1, 20), train_cfg.evaluation(), num_envs=1)
    env.physics.set_state(np.array([0]), _lying(g1, -0.5, 0.08), np.zeros((1, env.base_model.nv)))
    env._read_state(np.array([0]))
    assert env.physics.ground_contact(env.foot_body)[0] and env._terminated()[0]
    env.close()


def test_standing_on_the_feet_is_not_a_fall(g1):
    env = _env(g1, _ref(g1, 20), quiet_cfg(stepping="loop").evaluation(), num_envs=1)
    for _ in range(3):
        _, _, dones, _ = env.step(torch.zeros(1, g1.num_dof))
    assert not dones[0] and not env.physics.ground_contact(env.foot_body)[0]
    env.close()


def test_ppo_command_refuses_an_unknown_gain_set(tmp_path):
    from typer.testing import CliRunner

    from wmtrain.cli import app

    res = CliRunner().invoke(
        app, ["ppo", str(tmp_path), "--clip", "x", "--out", str(tmp_path / "r"), "--gains", "soft"]
    )
    assert res.exit_code != 0 and "--gains must be one of asap, beyondmimic" in res.output
    assert not (tmp_path / "r").exists()


# ---------------------------------------------------------------- the critic's optional domain parameters


def test_privileged_domain_gives_the_critic_the_drawn_parameters(g1):
    from wmtrain.env import observations as obs_mod

    cfg = dataclasses.replace(quiet_cfg(), randomization=RandomizationConfig(), privileged_domain=True)
    env = make_env(g1, cfg, num_envs=3, num_frames=30)
    base = make_env(g1, quiet_cfg(), num_envs=3, num_frames=30)
    priv, paper = env.get_observations()["privileged"].numpy(), base.get_observations()["privileged"].numpy()
    sizes = dict(obs_mod.domain_terms(g1.num_dof, len(env.com_ids)))
    assert priv.shape[1] == paper.shape[1] + sum(sizes.values()) and env.get_observations()["actor"].shape == \
        base.get_observations()["actor"].shape  # the actor's input is unchanged
    K, extra = g1.num_dof, priv[:, paper.shape[1]:]
    d = env.domain
    at = 1 + sizes["com_offset"] + K
    np.testing.assert_allclose(extra[:, at : at + K], d.kp_scale, rtol=1e-6)
    np.testing.assert_allclose(extra[:, 1 : 1 + sizes["com_offset"]], d.com_offset_m.reshape(3, -1), atol=1e-6)
    np.testing.assert_allclose(extra[:, -1], d.delay_steps * cfg.sim_dt_s, atol=1e-7)
    mass = env.base_model.body_mass
    np.testing.assert_allclose(extra[:, 0], d.mass_scale @ mass / mass.sum(), rtol=1e-6)
    assert np.ptp(extra[:, 0]) > 0  # drawn per environment


# ---------------------------------------------------------------- box feet


def test_box_feet_span_the_sole_capsules_contact_points_at_their_height(g1):
    import mujoco

    from wmtrain.env.config import PhysicsConfig
    from wmtrain.env.mujoco_env import build_sim_model

    caps = build_sim_model(g1, None, EnvConfig(physics=PhysicsConfig(foot_geoms="capsules")))
    box = build_sim_model(g1, None, EnvConfig())  # the default
    for foot in g1.foot_bodies:
        b = caps.body(foot).id
        ends = []
        for g in np.nonzero((caps.geom_bodyid == b) & (caps.geom_contype > 0))[0]:
            assert caps.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            axis = np.zeros(3)
            mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, caps.geom_size[g, 1]]), caps.geom_quat[g])
            ends += [caps.geom_pos[g] + axis - [0, 0, caps.geom_size[g, 0]],
                     caps.geom_pos[g] - axis - [0, 0, caps.geom_size[g, 0]]]  # where a flat capsule touches
        ends = np.array(ends)
        g = box.geom(f"{foot}_sole_box").id
        assert box.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        lo, hi = box.geom_pos[g] - box.geom_size[g], box.geom_pos[g] + box.geom_size[g]
        np.testing.assert_allclose(lo[:2], ends[:, :2].min(axis=0), atol=1e-9)
        np.testing.assert_allclose(hi[:2], ends[:, :2].max(axis=0), atol=1e-9)
        assert lo[2] == pytest.approx(ends[:, 2].min(), abs=1e-9)  # same sole height: standing height unchanged
        assert not np.any((box.geom_bodyid == box.body(foot).id) & (box.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)
                          & (box.geom_contype > 0))
        np.testing.assert_allclose(box.body_mass[box.body(foot).id], caps.body_mass[b])
