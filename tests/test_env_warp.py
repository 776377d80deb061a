"""MuJoCo Warp back end (on Warp's CPU device) against the C back end; ``--backend warp`` and ``--nproc`` runs.

Tolerances (why they are what they are: docs/scale.md "Equivalence test"): MuJoCo Warp computes in float32,
C MuJoCo in float64, with the same model, integrator, solver and collision functions (capsule/sphere/box–plane
primitives). Over 40 control steps (160 physics steps) of a standing, randomised, lightly pushed robot the
measured differences are ~4e-5 (qpos), ~3e-3 (qvel), ~2e-5 m (body positions), contact counts equal; the bounds
below are ~10-25× that. A hard push that makes a foot slip or stamp separates the two (float32 vs float64 at a
stick-slip transition: ~4e-3 rad, 0.6 rad/s after 40 steps), so the test pushes gently.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_env import make_env, quiet_cfg, save_standing_labels
from typer.testing import CliRunner

from wmtrain.env.config import EnvConfig

QPOS_TOL = 1e-3  # m / rad (root position, quaternion, joint angles)
QVEL_TOL = 3e-2  # m/s, rad/s
XPOS_TOL = 5e-4  # m, body positions
N = 3
STEPS = 40


@pytest.fixture(scope="module")
def pair(g1):
    """A C and a Warp back end on the same randomised model; building the Warp one compiles the kernels (once)."""
    from wmtrain.env.backend import CpuBackend
    from wmtrain.env.mujoco_env import build_sim_model
    from wmtrain.env.warp_backend import WarpBackend

    cfg = EnvConfig(stepping="loop")
    m = build_sim_model(g1, None, cfg)
    return m, CpuBackend(m, g1, cfg, N), WarpBackend(m, g1, cfg, N)


def _randomise(m, g1, backends, rng):
    ids = np.arange(N)
    mass = rng.uniform(0.8, 1.2, (N, m.nbody))
    mass[:, 0] = 1.0
    com = np.array([m.body("torso_link").id])
    off = rng.uniform(-0.1, 0.1, (N, 1, 3))
    fr = rng.uniform(0.5, 1.5, N)
    kp = g1.kp_nm_rad * rng.uniform(0.6, 1.25, (N, g1.num_dof))
    kd = g1.kd_nm_s_rad * rng.uniform(0.75, 1.25, (N, g1.num_dof))
    effort = g1.effort_limit_nm * np.array([1.0, 0.6, 1.0])[:, None]  # a torque gate of 0.6 on env 1
    q = np.tile(g1.default_qpos(), (N, 1))
    q[:, 7:] += rng.uniform(-0.05, 0.05, (N, g1.num_dof))
    v = np.zeros((N, m.nv))
    v[:, 0] = [0.0, 0.1, -0.1]
    for b in backends:
        b.set_domain(ids, mass, off, com, fr)
        b.set_gains(ids, kp, kd, effort)
        b.set_state(ids, q, v)


def test_warp_rollout_matches_the_c_backend_with_contacts(pair, g1):
    m, cpu, warp = pair
    _randomise(m, g1, (cpu, warp), np.random.default_rng(0))
    ids = np.arange(N)
    for a, b in zip(cpu.read(ids), warp.read(ids), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-5)  # reset: same state, same kinematics
    worst = np.zeros(3)
    contact_mismatch = 0
    traj = []
    for s in range(STEPS):
        targets = g1.default_pose_rad + 0.1 * np.sin(0.3 * s + np.arange(g1.num_dof))[None, None, :] * np.ones(
            (N, 4, 1)
        )
        force = np.zeros((N, 6))  # world wrench on the push body: force, torque
        if 10 <= s < 20:
            force[2, :3] = [15.0, -10.0, 0.0]  # a push on env 2 only
        cpu.step(targets, force)
        warp.step(targets, force)
        (qa, va, xa, _), (qb, vb, xb, _) = cpu.read(ids), warp.read(ids)
        worst = np.maximum(worst, [np.abs(qa - qb).max(), np.abs(va - vb).max(), np.abs(xa - xb).max()])
        ca, cb = cpu.contact_counts(), warp.contact_counts()
        assert np.all(ca > 0), "the feet must be on the ground (a contact-free test would prove little)"
        contact_mismatch += int(np.abs(ca - cb).sum())
        traj.append(qa)
    assert worst[0] < QPOS_TOL and worst[1] < QVEL_TOL and worst[2] < XPOS_TOL, worst
    assert contact_mismatch <= 2, f"contact counts differ by {contact_mismatch} over {STEPS} steps"
    # Worlds are really randomised independently: their trajectories differ by far more than the tolerance.
    traj = np.array(traj)
    assert np.abs(traj[:, 0] - traj[:, 1]).max() > 20 * QPOS_TOL
    assert np.abs(traj[:, 1, 1] - traj[:, 2, 1]).max() > 0.01  # the push moved env 2 sideways


def test_randomisation_lands_in_the_batched_model_fields(pair, g1):
    m, _, warp = pair
    ids = np.array([1])
    mass = np.full((1, m.nbody), 1.1)
    off = np.array([[[0.05, -0.02, 0.01]]])
    torso = m.body("torso_link").id
    warp.set_domain(ids, mass, off, np.array([torso]), np.array([0.7]))
    wm = warp.mass.cpu().numpy()
    np.testing.assert_allclose(wm[1], m.body_mass * 1.1, rtol=1e-6)
    np.testing.assert_allclose(warp.ipos.cpu().numpy()[1, torso], m.body_ipos[torso] + off[0, 0], atol=1e-6)
    assert np.all(warp.friction.cpu().numpy()[1, :, 0] == pytest.approx(0.7))
    assert not np.allclose(wm[0], wm[1])  # world 0 keeps its own row


def test_env_on_warp_gives_the_same_observations_and_rewards(g1):
    """The whole task (delay, pushes, randomisation, rewards) on both back ends, same seed and actions."""
    cfg = EnvConfig(stepping="loop", reference_state_init=False)
    env_c, env_w = (
        make_env(g1, cfg, num_envs=2, num_frames=60),
        make_env(g1, cfg, num_envs=2, num_frames=60, backend="warp"),
    )
    assert env_w.stepping == "warp" and env_c.stepping == "loop"
    np.testing.assert_allclose(env_c.domain.friction, env_w.domain.friction)
    torch.testing.assert_close(env_c.get_observations()["actor"], env_w.get_observations()["actor"], atol=1e-4, rtol=0)
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = torch.as_tensor(rng.normal(0, 0.3, (2, g1.num_dof)), dtype=torch.float32)
        oc, rc, dc, _ = env_c.step(a)
        ow, rw, dw, _ = env_w.step(a)
        assert torch.equal(dc, dw)
        torch.testing.assert_close(rc, rw, atol=2e-3, rtol=1e-3)
    np.testing.assert_allclose(env_c.qpos, env_w.qpos, atol=QPOS_TOL)
    torch.testing.assert_close(oc["actor"], ow["actor"], atol=5e-2, rtol=0)  # joint velocities ×1 in the frame
    env_c.close(), env_w.close()


def test_unknown_backend_is_refused(g1):
    with pytest.raises(ValueError, match="backend"):
        make_env(g1, quiet_cfg(), backend="physx")


def test_ppo_trains_one_iteration_on_the_warp_backend(g1, tmp_path):
    from wmtrain.cli import app
    from wmtrain.ppo import checkpoints

    labels = tmp_path / "labels"
    save_standing_labels(g1, labels, num_frames=20)
    run = tmp_path / "run"
    res = CliRunner().invoke(
        app,
        [
            "ppo",
            str(labels),
            "--clip",
            "stand",
            "--out",
            str(run),
            "--num-envs",
            "2",
            "--iterations",
            "1",
            "--backend",
            "warp",
        ],
    )
    assert res.exit_code == 0, res.output
    assert [p.name for p in checkpoints(run)] == ["model_0.pt"]
    assert json.loads((run / "run.json").read_text())["backend"] == "warp"
    from wmtrain.ppo import load_policy

    _, env = load_policy(run)  # play / evaluation: the C back end (per-environment MjData) whatever trained
    assert env.stepping != "warp" and len(env.sims) == 1
    summary = json.loads((run / "summary.json").read_text())
    assert np.isfinite(summary["final"]["mean_return"])


def test_two_process_gloo_training_keeps_the_ranks_in_sync(g1, tmp_path):
    """``--nproc 2`` on the CPU: torchrun, gloo, rsl_rl's distributed PPO; parameters equal on both ranks after."""
    from wmtrain.cli import app
    from wmtrain.ppo import checkpoints

    labels = tmp_path / "labels"
    save_standing_labels(g1, labels, num_frames=20)
    run = tmp_path / "run"
    res = CliRunner().invoke(
        app,
        [
            "ppo",
            str(labels),
            "--clip",
            "stand",
            "--out",
            str(run),
            "--num-envs",
            "2",
            "--iterations",
            "1",
            "--nproc",
            "2",
        ],
    )
    assert res.exit_code == 0, res.output
    assert [p.name for p in checkpoints(run)] == ["model_0.pt"]
    summary = json.loads((run / "summary.json").read_text())
    dist = summary["distributed"]
    assert dist["world_size"] == 2 and dist["backend"] == "gloo"
    assert len(dist["param_checksums"]) == 2 and dist["param_checksums"][0] == dist["param_checksums"][1]
    assert summary["env_steps_this_run"] == 2 * 2 * 24  # both ranks' environments count
    assert not (run / "_launch.json").exists()
