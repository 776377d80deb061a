"""Stage 2: WM torque gating on the simulator's actuator forces, the WM's input, widened networks, the CLI."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import torch
from test_env import make_env, make_labels, quiet_cfg

from wmtrain.finetune import widen_state_dict
from wmtrain.wm_gate import WMGate, future_reference_frames

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _actuator_torques(env, i: int) -> np.ndarray:
    """The joint torques MuJoCo itself applies to env i's joints now (qfrc_actuator after mj_forward)."""
    s = env.sims[i]
    d = mujoco.MjData(s.model)
    d.qpos[:], d.qvel[:], d.ctrl[:] = s.data.qpos, s.data.qvel, s.data.ctrl
    mujoco.mj_forward(s.model, d)
    return d.qfrc_actuator[env.dof_adr].copy()


@pytest.mark.parametrize("stepping", ["rollout", "loop"])
def test_weightless_joints_get_no_torque_and_active_ones_the_pd_torque(g1, stepping):
    K = g1.num_dof
    w = np.ones((2, K))
    w[:, ::2] = 0.0  # every other joint weightless
    w[1, 1] = 0.5  # a half-relaxed joint: the gate must act AFTER the effort clip
    env = make_env(g1, quiet_cfg(stepping=stepping), num_envs=2, torque_gate=lambda e: w)
    a = torch.full(
        (2, K), 30.0
    )  # a large action (a = 4 asks for the full effort): several joints saturate at their effort limit
    env.step(a)
    q, qd = env.qpos[:, env.qpos_adr], env.qvel[:, env.dof_adr]
    target = env.default_dof + env.action_scale * a.numpy()
    kp, kd = env.kp_nominal, env.kd_nominal
    tau_pd = np.clip(kp * (target - q) - kd * qd, -env.effort, env.effort)  # clip(τ_PD), no randomisation
    for i in range(2):
        applied = _actuator_torques(env, i)
        assert np.all(applied[::2] == 0.0)  # weightless: exactly no torque
        active = np.arange(K) % 2 == 1
        active[1] = i == 0
        np.testing.assert_allclose(applied[active], tau_pd[i, active], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(env.pd_torque(target, q, qd)[i], applied, rtol=1e-6, atol=1e-6)
    assert abs(tau_pd[1, 1]) == pytest.approx(env.effort[1])  # it saturates, so clip-then-gate ≠ gate-then-clip
    assert _actuator_torques(env, 1)[1] == pytest.approx(0.5 * tau_pd[1, 1])


def _tiny_wm(K, history=2, future=3, num_envs=2):
    from wmtrain.wm.config import WMConfig
    from wmtrain.wm.inference import WMInference
    from wmtrain.wm.model import build_model

    cfg = WMConfig(history_frames=history, future_frames=future, hidden_sizes=[8, 8], lstm_layers=1)
    torch.manual_seed(0)
    return WMInference(build_model(cfg, K), history, future, num_envs=num_envs), cfg


def _ramp_labels(g1, T=60):
    """A reference whose hip and knee joints move, so it differs from a robot that stands still."""
    from conftest import standing_motion

    m = standing_motion(g1, T)
    ramp = np.linspace(0.0, 0.6, T)[:, None]
    m.dof_pos_rad[:, :4] += ramp
    return make_labels(g1, T, motion=m)


def test_wm_input_is_the_robots_own_history_not_the_reference(g1):
    from wmtrain.env.reference import reference_from_labels
    from wmtrain.env.vec_env import G1TrackingEnv

    K = g1.num_dof
    wm, _ = _tiny_wm(K)
    seen = []
    orig = wm.step_window
    wm.step_window = lambda x: (seen.append(x.clone()), orig(x))[1]
    gate = WMGate(wm)
    cfg = quiet_cfg()
    ref = reference_from_labels(_ramp_labels(g1), g1, cfg.control_dt_s)
    env = G1TrackingEnv(ref, cfg, num_envs=2, seed=0, profile=g1, **gate.hooks())
    robot_q = [env.qpos[:, env.qpos_adr].copy()]
    for _ in range(4):
        env.step(torch.zeros(2, K))  # hold the default pose: the robot does not follow the ramp
        robot_q.append(env.qpos[:, env.qpos_adr].copy())
    x = seen[-1].reshape(2, 2 + 1 + 3, K).numpy()
    k = np.minimum(env.ref_step, ref.num_steps - 1)
    np.testing.assert_allclose(x[:, 0], robot_q[-3], atol=1e-5)  # q_h: the robot's own past positions
    np.testing.assert_allclose(x[:, 1], robot_q[-2], atol=1e-5)
    np.testing.assert_allclose(x[:, 2], robot_q[-1], atol=1e-5)  # q_t: the robot now
    np.testing.assert_allclose(
        x[:, 3:], ref.dof_pos_rad[[[kk, kk + 1, kk + 2] for kk in k]], atol=1e-5
    )  # q^r_f from the phase
    # the check can fail: robot and reference really differ at those times
    assert np.abs(x[:, 0, :4] - ref.dof_pos_rad[k - 2][:, :4]).max() > 0.02
    # the observation group "wm" is the WM output and it gates the next step
    assert env.get_observations()["wm"].shape == (2, K)
    np.testing.assert_allclose(env.get_observations()["wm"].numpy(), gate.w, atol=1e-6)
    env.step(torch.zeros(2, K))
    assert gate.w is not None and np.all((gate.w >= 0) & (gate.w <= 1))


def test_wm_state_is_reset_per_environment_on_episode_reset(g1):
    from wmtrain.wm.inference import WMInference

    K = g1.num_dof
    wm, _ = _tiny_wm(K)
    gate = WMGate(wm)
    env = make_env(g1, quiet_cfg(), num_envs=2, **gate.hooks())
    for _ in range(3):
        env.step(torch.zeros(2, K))
    h0 = wm._h[:, 0].clone()
    env._reset_ids(np.array([1]))
    env._observe(np.array([1]))  # what env.step does after env 1 is done
    # env 1 restarted: its w equals a brand-new WM's first output on the same input ...
    fresh = WMInference(wm.model, wm.history_frames, wm.future_frames, num_envs=1)
    w_fresh = fresh.step(gate.last_q_now[1:2].astype(np.float32), gate.last_q_future[1:2].astype(np.float32))
    np.testing.assert_allclose(gate.w[1], w_fresh[0], atol=1e-6)
    # ... while env 0 carried on from its state (one more step from h0, not from zero)
    assert not torch.allclose(h0, torch.zeros_like(h0))
    w0_fresh = fresh.step(gate.last_q_now[0:1].astype(np.float32), gate.last_q_future[0:1].astype(np.float32))
    fresh.reset()
    w0_fresh = fresh.step(gate.last_q_now[0:1].astype(np.float32), gate.last_q_future[0:1].astype(np.float32))
    assert not np.allclose(gate.w[0], w0_fresh[0], atol=1e-7)


def test_future_frames_repeat_the_last_frame_past_the_end():
    ref = np.arange(5, dtype=float)[:, None] * np.ones((1, 2))
    f = future_reference_frames(ref, np.array([0, 3]), 3)
    np.testing.assert_array_equal(f[0, :, 0], [0, 1, 2])
    np.testing.assert_array_equal(f[1, :, 0], [3, 4, 4])


def test_widened_policy_starts_out_identical(g1):
    from rsl_rl.models import MLPModel

    K = g1.num_dof
    obs_small = {"actor": torch.randn(5, 30)}
    from tensordict import TensorDict

    td = TensorDict({"actor": obs_small["actor"], "wm": torch.rand(5, K)}, batch_size=[5])
    small = MLPModel(td, {"actor": ["actor"]}, "actor", K, hidden_dims=[16, 8], obs_normalization=True)
    small.obs_normalizer.update(torch.randn(64, 30) * 3 + 1)
    big = MLPModel(td, {"actor": ["actor", "wm"]}, "actor", K, hidden_dims=[16, 8], obs_normalization=True)
    big.load_state_dict(widen_state_dict(small.state_dict(), K))
    small.eval(), big.eval()
    with torch.no_grad():
        a = small(td)
        td2 = td.clone()
        td2["wm"] = torch.rand(5, K)
        b, c = big(td), big(td2)
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(a, c)  # and it does not yet depend on w


def test_finetune_from_the_wrong_run_kind_is_refused(tmp_path):
    from wmlabel.errors import InputError
    from wmtrain.finetune import finetune

    run = tmp_path / "run"
    run.mkdir()
    doc = {"kind": "wm_ft", "labels": "labels", "clip_id": "sit", "env": {}, "ppo": {}}
    (run / "run.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="stage-1"):
        finetune(run, tmp_path / "wm.pt", tmp_path / "out", iterations=1)


def test_load_widened_keeps_the_stage1_learning_rate(g1, tmp_path):
    from wmtrain.finetune import load_widened
    from wmtrain.rl.config import PPOConfig
    from wmtrain.rl.rsl_adapter import FIRST_LAYER_WEIGHT, model_modules, set_learning_rate, set_next_iteration
    from wmtrain.runs import make_runner

    # a fixed schedule keeps the learning rate set below through the one iteration that writes the checkpoint
    cfg = PPOConfig(actor_hidden_dims=(16,), critic_hidden_dims=(16,), schedule="fixed", num_steps_per_env=4)
    K = g1.num_dof
    small = make_runner(make_env(g1, quiet_cfg(), num_envs=2, num_frames=20), cfg, tmp_path, "cpu", quiet=True)
    wm, _ = _tiny_wm(K)
    big = make_runner(
        make_env(g1, quiet_cfg(), num_envs=2, num_frames=20, **WMGate(wm).hooks()), cfg, None, "cpu", quiet=True
    )
    set_learning_rate(small.alg, 3.3e-4)
    set_next_iteration(small, 41)
    small.learn(1)
    assert load_widened(big, tmp_path / "model_41.pt", K) == 41
    assert big.alg.learning_rate == pytest.approx(3.3e-4)
    actor_group, critic_group = big.alg.optimizer.param_groups  # the critic keeps its own fixed rate
    assert actor_group["lr"] == pytest.approx(3.3e-4) and critic_group["lr"] == pytest.approx(cfg.critic_learning_rate)
    w_small = model_modules(small.alg)[0].state_dict()[FIRST_LAYER_WEIGHT]
    w_big = model_modules(big.alg)[0].state_dict()[FIRST_LAYER_WEIGHT]
    torch.testing.assert_close(w_big[:, : w_small.shape[1]], w_small)
    assert torch.count_nonzero(w_big[:, w_small.shape[1] :]) == 0


def test_stage2_ends_episodes_by_the_robot_not_by_tracking_error(g1):
    """A standing robot 0.30 m below the reference's pelvis (as when the WM lets it drop onto a seat lower than the
    demonstrated one) ends a stage-1 episode (root-height threshold 0.25 m) but not a stage-2 one; the pelvis on
    the floor ends both."""
    from conftest import standing_motion

    from wmtrain.env.reference import reference_from_labels
    from wmtrain.env.vec_env import G1TrackingEnv
    from wmtrain.finetune import stage2_env_config

    m = standing_motion(g1, 20, 50.0, "high")
    m.root_pos_m[:, 2] += 0.30
    ref = reference_from_labels(make_labels(g1, motion=m), g1, 0.02)
    stage1 = quiet_cfg(stepping="loop")
    for cfg, fell_low in ((stage1, True), (stage2_env_config(stage1), False)):
        env = G1TrackingEnv(ref, cfg, num_envs=1, seed=0, profile=g1)
        q = g1.qpos_from(np.array([0.0, 0.0, g1.default_root_height_m]), np.array([1.0, 0, 0, 0]), g1.default_pose_rad)
        env.physics.set_state(np.array([0]), q[None], np.zeros((1, env.base_model.nv)))
        env._read_state(np.array([0]))
        assert bool(env._terminated()[0]) is fell_low
        q[2] = 0.1  # pelvis below fall_pelvis_height_m: a fall for both
        env.physics.set_state(np.array([0]), q[None], np.zeros((1, env.base_model.nv)))
        env._read_state(np.array([0]))
        assert bool(env._terminated()[0])
        env.close()
    assert stage2_env_config(stage1, "tracking").terminations.mode == "tracking"
    assert not stage2_env_config(stage1).assist.enabled
