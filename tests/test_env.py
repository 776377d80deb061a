"""The G1 tracking environment: rewards, observation layout, randomisation, delay, terminations, replay."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO, standing_motion

from wmlabel import rotations as rot
from wmtrain.env import observations as O
from wmtrain.env import rewards as R
from wmtrain.env import terminations as T
from wmtrain.env.config import EnvConfig, PushConfig, RandomizationConfig, RewardConfig
from wmtrain.env.randomization import PushState, delayed_action_index, sample_domain

# ---------------------------------------------------------------- helpers (also used by test_ppo.py)


def make_labels(profile, num_frames: int = 100, fps: float = 50.0, clip_id: str = "stand", motion=None, scene=None):
    """A Labels around ``motion`` (default: standing still) with every joint active and a flat scene."""
    from wmlabel.motion import Labels
    from wmlabel.scene import Scene

    m = motion if motion is not None else standing_motion(profile, num_frames, fps, clip_id)
    n, K = m.num_frames, profile.num_dof
    empty3 = [np.zeros((0, 3)) for _ in range(n)]
    return Labels(
        motion=m,
        contact_bodies=[[] for _ in range(n)],
        contact_points_m=empty3,
        contact_normals=[np.zeros((0, 3)) for _ in range(n)],
        contact_point_bodies=[[] for _ in range(n)],
        supporting_bodies=[[] for _ in range(n)],
        com_pos_m=np.tile([0.0, 0.0, 0.6], (n, 1)),
        support_polygon_xy_m=[np.zeros((0, 2)) for _ in range(n)],
        com_in_support=np.ones(n, bool),
        weightless_interval=np.zeros(n, bool),
        joint_active=np.ones((n, K), bool),
        wm_target=np.ones((n, K)),
        metadata={"scene": (scene or Scene()).to_dict(), "params": {}},
    )


def save_standing_labels(profile, out_dir: Path, num_frames: int = 100, clip_id: str = "stand") -> Path:
    from wmlabel import dataset as wds
    from wmlabel.motion import save_labels

    return save_labels(make_labels(profile, num_frames, clip_id=clip_id), wds.clip_path(out_dir, clip_id))


def quiet_cfg(**kw) -> EnvConfig:
    """No randomisation, no pushes, episodes from the first frame: deterministic physics."""
    base = dict(
        randomization=RandomizationConfig(enabled=False), pushes=PushConfig(enabled=False), reference_state_init=False
    )
    base.update(kw)
    return EnvConfig(**base)


def make_env(profile, cfg=None, num_envs=2, num_frames=100, scene=None, **kw):
    from wmtrain.env.reference import reference_from_labels
    from wmtrain.env.vec_env import G1TrackingEnv

    cfg = cfg or quiet_cfg()
    ref = reference_from_labels(make_labels(profile, num_frames, scene=scene), profile, cfg.control_dt_s)
    return G1TrackingEnv(ref, cfg, num_envs=num_envs, seed=0, profile=profile, **kw)


def quat_z(angle):
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def quat_x(angle):
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def reward_state(N=1, B=3, K=4, F=2) -> R.RewardState:
    """A state with zero errors everywhere; tests perturb single fields."""
    ident = np.tile([1.0, 0.0, 0.0, 0.0], (N, 1))
    z = lambda *s: np.zeros(s)  # noqa: E731
    return R.RewardState(
        body_pos_m=z(N, B, 3),
        ref_body_pos_m=z(N, B, 3),
        root_quat_wxyz=ident.copy(),
        ref_root_quat_wxyz=ident.copy(),
        root_lin_vel_m_s=z(N, 3),
        ref_root_lin_vel_m_s=z(N, 3),
        dof_pos_rad=z(N, K),
        ref_dof_pos_rad=z(N, K),
        dof_vel_rad_s=z(N, K),
        ref_dof_vel_rad_s=z(N, K),
        dof_acc_rad_s2=z(N, K),
        action=z(N, K),
        prev_action=z(N, K),
        torque_nm=z(N, K),
        feet_quat_wxyz=np.tile([1.0, 0.0, 0.0, 0.0], (N, F, 1)),
        terminated=np.zeros(N, bool),
    )


# ---------------------------------------------------------------- rewards


def test_task_rewards_match_hand_computed_values():
    s = reward_state()
    s.body_pos_m[0, 0] = [0.1, 0.0, 0.0]
    s.body_pos_m[0, 2] = [0.0, 0.2, 0.2]
    assert R.keypoint_position(s)[0] == pytest.approx(math.exp(-0.1 * (0.01 + 0.04 + 0.04)))
    s.root_quat_wxyz[0] = quat_z(0.3)
    assert R.root_rotation(s)[0] == pytest.approx(math.exp(-0.3))
    s.ref_root_quat_wxyz[0] = quat_z(-0.2)  # relative rotation 0.5 rad
    assert R.root_rotation(s)[0] == pytest.approx(math.exp(-0.5))
    s.root_lin_vel_m_s[0] = [0.3, 0.4, 0.0]
    assert R.root_velocity(s)[0] == pytest.approx(math.exp(-0.5))  # ‖·‖, not squared
    mask = np.array([1.0, 1.0, 0.0, 1.0])  # joint 2 is a foot joint
    s.dof_pos_rad[0] = [0.1, -0.2, 5.0, 0.0]
    assert R.joint_position(s, mask)[0] == pytest.approx(math.exp(-(0.01 + 0.04)))
    s.dof_vel_rad_s[0] = [0.0, 1.0, 9.0, -0.5]
    assert R.joint_velocity(s, mask)[0] == pytest.approx(math.exp(-(1.0 + 0.25)))
    s.terminated[0] = True
    assert R.termination(s)[0] == 1.0


def test_regularisation_rewards_are_asaps_squared_norms():
    s = reward_state()
    s.dof_acc_rad_s2[0] = [3.0, 4.0, 0.0, 0.0]
    assert R.joint_acceleration(s)[0] == pytest.approx(25.0)  # 3² + 4², not ‖·‖ = 5
    s.dof_vel_rad_s[0] = [0.0, 0.0, 6.0, 8.0]
    assert R.joint_velocity_penalty(s)[0] == pytest.approx(100.0)
    s.action[0] = [1.0, 1.0, 1.0, 1.0]
    s.prev_action[0] = [0.0, 1.0, 0.5, 3.0]
    assert R.action_rate(s)[0] == pytest.approx(1.0 + 0.25 + 4.0)
    s.torque_nm[0] = [12.0, 0.0, 5.0, 0.0]
    assert R.torque(s)[0] == pytest.approx(169.0)
    # Weighted as the paper's table with the control period: −1e−6 · 169 N² m² · 0.02 s.
    _, terms = R.compute_rewards(s, RewardConfig(), np.ones(4), 0.02)
    assert terms["torque"][0] == pytest.approx(-1e-6 * 169.0 * 0.02)
    assert terms["action_rate"][0] == pytest.approx(-0.5 * 5.25 * 0.02)
    # Left foot rolled 0.3 rad, right foot pitched 0.2 rad: |g_xy| = sin of each tilt.
    s.feet_quat_wxyz[0, 0] = quat_x(0.3)
    s.feet_quat_wxyz[0, 1] = np.array([math.cos(0.1), 0.0, math.sin(0.1), 0.0])
    assert R.feet_orientation(s)[0] == pytest.approx(math.sin(0.3) + math.sin(0.2))
    # Feet yawed +0.2 and −0.1 relative to a root at yaw 0.5; wrapping across ±π too.
    s.root_quat_wxyz[0] = quat_z(0.5)
    s.feet_quat_wxyz[0, 0] = quat_z(0.7)
    s.feet_quat_wxyz[0, 1] = quat_z(0.4)
    assert R.feet_heading(s)[0] == pytest.approx(math.hypot(0.2, 0.1))
    s.root_quat_wxyz[0] = quat_z(3.1)
    s.feet_quat_wxyz[0] = [quat_z(-3.1), quat_z(3.1)]
    assert R.feet_heading(s)[0] == pytest.approx(2 * math.pi - 6.2, abs=1e-9)


def test_compute_rewards_weights_every_term_and_scales_by_dt():
    s = reward_state()
    s.body_pos_m[0, 0] = [0.5, 0.0, 0.0]
    s.action[0] = [0.2, 0.0, 0.0, 0.0]
    s.terminated[0] = True
    cfg = RewardConfig()
    mask = np.ones(4)
    total, terms = R.compute_rewards(s, cfg, mask, 0.02)
    assert set(terms) == set(R.TERMS) == set(vars(cfg.weights))
    raw = R.raw_terms(s, cfg, mask)
    expected = sum(getattr(cfg.weights, k) * 0.02 * v[0] for k, v in raw.items())
    assert total[0] == pytest.approx(expected)
    assert terms["termination"][0] == pytest.approx(-200 * 0.02)
    assert terms["joint_position"][0] == pytest.approx(32 * 0.02)
    total_unscaled, _ = R.compute_rewards(s, RewardConfig(scale_by_dt=False), mask, 0.02)
    assert total_unscaled[0] == pytest.approx(expected / 0.02)


def test_env_excludes_ankles_from_joint_terms(g1):
    env = make_env(g1, num_envs=1, num_frames=20)
    excluded = [n for n, m in zip(g1.joint_names, env.non_feet_mask, strict=True) if m == 0]
    assert excluded == ["left_ankle_pitch", "left_ankle_roll", "right_ankle_pitch", "right_ankle_roll"]


# ---------------------------------------------------------------- observations


def _doc_table(marker: str) -> list[tuple[str, int, int]]:
    text = (REPO / "docs" / "env.md").read_text()
    block = re.search(f"<!-- {marker} -->(.*?)<!-- /{marker} -->", text, re.S).group(1)
    rows = []
    for line in block.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows.append((cells[0], int(cells[1]), int(cells[2])))
    return rows


def test_observation_layout_matches_documented_table(g1):
    assert O.layout(O.actor_terms(g1.num_dof)) == _doc_table("actor-frame-table")
    assert O.layout(O.PRIVILEGED_TERMS) == _doc_table("privileged-table")
    cfg = quiet_cfg(history_steps=3)
    env = make_env(g1, cfg, num_envs=3, num_frames=20)
    obs = env.get_observations()
    frame = O.actor_frame_size(g1.num_dof)
    assert frame == 153
    assert tuple(obs["actor"].shape) == (3, frame * 4)
    assert tuple(obs["privileged"].shape) == (3, 7)


def test_observation_values_sit_at_their_documented_offsets(g1):
    env = make_env(g1, num_envs=2, num_frames=30)
    a = torch.full((2, g1.num_dof), 0.1)
    a[1] = -0.2
    obs, *_ = env.step(a)
    x = obs["actor"].numpy().astype(np.float64)
    lay = {n: (o, s) for n, o, s in O.layout(O.actor_terms(g1.num_dof))}
    sl = lambda n: slice(lay[n][0], lay[n][0] + lay[n][1])  # noqa: E731
    np.testing.assert_allclose(x[:, sl("dof_pos")], env.qpos[:, env.qpos_adr], atol=1e-5)
    np.testing.assert_allclose(x[:, sl("dof_vel")], env.qvel[:, env.dof_adr], atol=1e-4)
    np.testing.assert_allclose(x[:, sl("root_ang_vel")], env.qvel[:, 3:6], atol=1e-5)
    np.testing.assert_allclose(x[:, sl("prev_action")], a.numpy(), atol=1e-6)
    np.testing.assert_allclose(x[:, sl("ref_dof_pos")], np.tile(g1.default_pose_rad, (2, 1)), atol=1e-5)
    g = x[:, sl("projected_gravity")]
    assert np.allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-5) and np.all(g[:, 2] < -0.9)
    # Flat ground: every terrain sample reads the pelvis height.
    np.testing.assert_allclose(x[:, sl("terrain_height")], np.repeat(env.qpos[:, 2:3], 32, axis=1), atol=1e-5)
    # History: the previous frame (the reset frame) follows the current one, oldest first.
    obs2, *_ = env.step(a)
    x2 = obs2["actor"].numpy()
    F = O.actor_frame_size(g1.num_dof)
    np.testing.assert_allclose(x2[:, -F:], x[:, :F], atol=1e-6)
    priv = obs2["privileged"].numpy()
    np.testing.assert_allclose(priv[:, 3], 1.0)  # scene friction, no randomisation
    np.testing.assert_allclose(priv[:, 4:7], 0.0)  # no pushes


def test_terrain_samples_see_a_box_rotated_with_the_heading(g1):
    from wmlabel.scene import Box, Scene

    # A 0.2 m high box covering x > 0.1 in front of the robot.
    scene = Scene(name="step", boxes=[Box("step", [0.6, 0.0, 0.1], [0.5, 1.0, 0.1])])
    env = make_env(g1, num_envs=1, num_frames=20, scene=scene)
    offs = O.height_sample_offsets(0.5)
    assert offs.shape == (32, 2) and np.abs(offs).max() == pytest.approx(0.25)
    root = np.array([[0.0, 0.0, 0.7]])
    z = env.heightmap(O.height_sample_points(root, np.array([[1.0, 0, 0, 0]]), offs))
    h = O.terrain_heights(root, z[None] if z.ndim == 1 else z, 2.0)[0]
    front = offs[:, 0] > 0.1
    np.testing.assert_allclose(h[front], 0.5, atol=1e-6)
    np.testing.assert_allclose(h[~front], 0.7, atol=1e-6)
    # Facing +y (yaw 90°) the box is to the robot's right: the samples with heading-frame y < −0.1 see it.
    z = env.heightmap(O.height_sample_points(root, quat_z(math.pi / 2)[None], offs))
    h = O.terrain_heights(root, z, 2.0)[0]
    right = offs[:, 1] < -0.1
    np.testing.assert_allclose(h[right], 0.5, atol=1e-6)
    np.testing.assert_allclose(h[~right], 0.7, atol=1e-6)


def test_extra_observation_group_and_torque_gate_hooks(g1):
    calls = []

    def gate(env):
        calls.append(env.ref_step.copy())
        return np.zeros((env.num_envs, env.num_actions))  # all motors off

    env = make_env(
        g1, num_envs=2, num_frames=20, torque_gate=gate, extra_obs=lambda e: np.ones((e.num_envs, 5)), extra_obs_dim=5
    )
    obs = env.get_observations()
    assert tuple(obs["wm"].shape) == (2, 5)
    env.step(torch.ones(2, g1.num_dof))
    assert len(calls) == 1
    assert np.all(env.sims[0].model.actuator_gainprm[env.sims[0].act, 0] == 0.0)
    assert np.all(env.last_torque == 0.0)


# ---------------------------------------------------------------- randomisation and delay


def test_randomised_parameters_fall_inside_the_paper_ranges(g1):
    cfg = RandomizationConfig()
    p = sample_domain(cfg, np.random.default_rng(1), 500, 31, 23, 1, 0.005)
    for arr, (lo, hi) in (
        (p.mass_scale[:, 1:], cfg.link_mass_scale),
        (p.com_offset_m, cfg.com_offset_m),
        (p.friction, cfg.friction),
        (p.motor_strength, cfg.motor_strength_scale),
        (p.kp_scale, cfg.kp_scale),
        (p.kd_scale, cfg.kd_scale),
        (p.delay_ms, cfg.action_delay_ms),
    ):
        assert arr.min() >= lo and arr.max() <= hi
        assert arr.max() - arr.min() > 0.8 * (hi - lo)  # the whole range is used
    assert set(np.unique(p.delay_steps)) == {1, 2, 3, 4, 5}
    # ...and they reach the simulated models.
    env = make_env(g1, EnvConfig(pushes=PushConfig(enabled=False)), num_envs=4, num_frames=20)
    base = env.base_model
    for i, sim in enumerate(env.sims):
        ratio = sim.model.body_mass[1:] / base.body_mass[1:]
        assert ratio.min() >= 0.8 - 1e-12 and ratio.max() <= 1.2 + 1e-12
        np.testing.assert_allclose(ratio, env.domain.mass_scale[i, 1:])
        off = sim.model.body_ipos[env.com_ids] - base.body_ipos[env.com_ids]
        assert np.all(np.abs(off) <= 0.1 + 1e-12)
        assert np.all(sim.model.geom_friction[:, 0] == env.domain.friction[i])
        kp = sim.model.actuator_gainprm[sim.act, 0]
        np.testing.assert_allclose(kp, env.kp_nominal * env.domain.kp_scale[i] * env.domain.motor_strength[i])
        kd = -sim.model.actuator_biasprm[sim.act, 2]
        np.testing.assert_allclose(kd, env.kd_nominal * env.domain.kd_scale[i] * env.domain.motor_strength[i])


def test_delayed_action_index():
    idx = delayed_action_index(np.array([0, 1, 4, 5]), 4)
    np.testing.assert_array_equal(idx, [[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 1, 1], [2, 1, 1, 1]])


def test_action_delay_really_delays(g1):
    """Same start, same model: a 25 ms delay hides a new action for a whole 20 ms control step."""
    env = make_env(g1, num_envs=4, num_frames=30)
    env.domain.delay_steps[:] = [5, 5, 2, 0]
    a = torch.zeros(4, g1.num_dof)
    a[1:, g1.joint_names.index("left_elbow")] = 2.0
    env.step(a)
    q1 = env.qpos.copy()
    np.testing.assert_allclose(q1[1], q1[0], atol=1e-12)  # delay 5: nothing of the new action yet
    assert np.abs(q1[2] - q1[0]).max() > 1e-4  # delay 2 steps: the action acted for 2 of 4 steps
    assert np.abs(q1[3] - q1[0]).max() > np.abs(q1[2] - q1[0]).max()  # no delay acted longer
    env.step(a)
    assert np.abs(env.qpos[1] - env.qpos[0]).max() > 1e-4  # and it arrives one control step later


def test_pushes_start_hold_and_stop():
    ps = PushState(
        PushConfig(interval_s=(0.1, 0.1), duration_s=(0.1, 0.1), force_n=(50.0, 50.0)), 2, np.random.default_rng(0)
    )
    forces = [np.linalg.norm(ps.advance(0.02)[0]) for _ in range(30)]
    on = np.array(forces) > 0
    assert on.any() and (~on).any()
    np.testing.assert_allclose(np.array(forces)[on], 50.0)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0])))[::2]
    assert set(runs) <= {5, 6}  # 0.1 s at 0.02 s per step


# ---------------------------------------------------------------- terminations and replay


def test_termination_functions():
    assert T.root_height_error(np.array([0.5, 0.7]), np.array([0.76, 0.76]), 0.25).tolist() == [True, False]
    g_up = np.array([[0.0, 0.0, -1.0]])
    g_tilt = np.array([[math.sin(0.9), 0.0, -math.cos(0.9)]])
    assert T.tilt_error(g_tilt, g_up, 0.8)[0] and not T.tilt_error(g_up, g_up, 0.8)[0]
    assert T.non_finite(np.array([[np.nan, 0.0]]), np.zeros((1, 2)))[0]
    assert T.clip_end(np.array([8, 9]), 10).tolist() == [False, True]


def test_env_terminates_a_fallen_robot_and_times_out_at_the_clip_end(g1):
    env = make_env(g1, num_envs=2, num_frames=11)  # 0.2 s → 11 control steps at 50 Hz
    # Env 0: lay the robot on its side.
    sim = env.sims[0]
    q = sim.data.qpos.copy()
    q[2] = 0.3
    q[3:7] = quat_x(1.4)
    sim.set_state(q, np.zeros(sim.model.nv))
    _, rew, dones, extras = env.step(torch.zeros(2, g1.num_dof))
    assert dones.tolist() == [1, 0] and extras["time_outs"].tolist() == [False, False]
    assert rew[0] < rew[1] - 3.0  # the −200·dt termination penalty
    steps = 1
    while not dones[1]:
        _, _, dones, extras = env.step(torch.zeros(2, g1.num_dof))
        steps += 1
    assert steps == env.reference.num_steps - 1 and bool(extras["time_outs"][1])


def test_reference_replay_keeps_standing_robot_upright(g1):
    """Zero-noise PD tracking of a standing clip (actions = reference offsets = 0) for 3 s.

    With the README's 10 Hz servo gains open-loop PD tips forward after ≈1.2 s (docs/env.md), so the
    replay uses stiff servos; it checks reference, initial state and PD wiring agree."""
    env = make_env(g1, quiet_cfg(pd_gain_scale=10.0), num_envs=1, num_frames=151)
    r = env.reference
    tilt, dz = [], []
    for _ in range(r.num_steps - 1):
        k = env.ref_step[0]
        a = (r.dof_pos_rad[k + 1] - env.default_dof) / env.action_scale
        _, _, dones, extras = env.step(torch.as_tensor(a[None], dtype=torch.float32))
        if dones[0]:
            break
        g = O.projected_gravity(env.qpos[:, 3:7])[0]
        tilt.append(math.acos(-g[2]))
        dz.append(abs(env.qpos[0, 2] - r.root_pos_m[env.ref_step[0], 2]))
    assert not dones[0] or bool(extras["time_outs"][0])
    assert len(tilt) == r.num_steps - 2
    assert max(tilt) < 0.1 and max(dz) < 0.05


def test_reference_resampling_and_fk(g1):
    from wmtrain.env.reference import reference_from_motion

    m = standing_motion(g1, 31, 30.0)  # 1 s at 30 fps
    m.root_pos_m[:, 0] = np.linspace(0.0, 0.5, 31)  # 0.5 m/s forward
    ref = reference_from_motion(m, g1, 0.02)
    assert ref.num_steps == 51
    np.testing.assert_allclose(ref.root_lin_vel_m_s[:, 0], 0.5, atol=1e-9)
    pelvis = ref.body_names.index("pelvis")
    np.testing.assert_allclose(ref.body_pos_m[:, pelvis], ref.root_pos_m, atol=1e-9)
    q = rot.quat_from_rotvec(np.array([[0.0, 0.0, 0.1 * k] for k in range(31)]))
    m2 = m.replace(root_quat_wxyz=q)
    ref2 = reference_from_motion(m2, g1, 0.02)
    np.testing.assert_allclose(ref2.root_ang_vel_rad_s[:-1, 2], 3.0, atol=1e-6)  # 0.1 rad per 1/30 s
