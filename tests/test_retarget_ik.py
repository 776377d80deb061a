"""The IK core: rotation-error convention, convergence on reachable targets (vs mink), limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wmlabel.retarget import default_config
from wmlabel.retarget.ik import solve_dls
from wmlabel.retarget.ik_mink import solve_mink
from wmlabel.retarget.targets import Targets
from wmlabel.robots.kinematics import replay


def test_rotation_error_convention_is_world_rotation_vector():
    """The solve's rotation error: R_c · subQuat(q_t, q_c) is the world rotation vector taking R_c to R_t."""
    from scipy.spatial.transform import Rotation as R

    from wmlabel import rotations as rot

    rng = np.random.default_rng(0)
    res = np.zeros(3)
    for _ in range(5):
        Rc = R.random(random_state=rng)
        w = rng.normal(size=3)
        w *= 2.5 / np.linalg.norm(w)
        Rt = R.from_rotvec(w) * Rc
        mujoco.mju_subQuat(res, rot.rotation_to_wxyz(Rt).reshape(-1), rot.rotation_to_wxyz(Rc).reshape(-1))
        np.testing.assert_allclose(Rc.as_matrix() @ res, w, atol=1e-9)


def _targets_from_robot(profile, config, qpos):
    names = [b.body for b in config.bodies]
    rep = replay(profile.model, qpos)
    pos, mat = rep.body_pos(names), rep.body_rotation(names)
    return Targets(pos=pos, rot=mat, stance=np.zeros((len(qpos), 2), bool), scales={})


def test_dls_reaches_reachable_targets_and_matches_mink(g1):
    cfg = default_config(g1)
    rng = np.random.default_rng(5)
    T = 8
    # a smooth reachable trajectory: default pose slowly bending, root moving, feet off the floor
    q = np.tile(g1.default_qpos(), (T, 1))
    q[:, 2] += 0.3
    dq = rng.normal(scale=0.25, size=g1.num_dof)
    lo, hi = g1.joint_limits_rad.T
    for t in range(T):
        q[t, g1.qpos_adr] = np.clip(g1.default_pose_rad + dq * t / T, lo + 0.05, hi - 0.05)
    tg = _targets_from_robot(g1, cfg, q)
    out = solve_dls(g1, cfg, tg, fps=30.0)
    pos = replay(g1.model, out).body_pos([b.body for b in cfg.bodies])
    err_dls = np.linalg.norm(pos - tg.pos, axis=-1).mean()
    assert err_dls < 0.01
    out_m = solve_mink(g1, cfg, tg, fps=30.0, max_iterations=30)
    pos_m = replay(g1.model, out_m).body_pos([b.body for b in cfg.bodies])
    err_mink = np.linalg.norm(pos_m - tg.pos, axis=-1).mean()
    assert err_dls <= err_mink + 0.005
    for o in (out, out_m):
        dof = o[:, g1.qpos_adr]
        assert np.all(dof >= lo - 1e-9) and np.all(dof <= hi + 1e-9)


def test_unreachable_targets_stay_within_limits(g1):
    cfg = default_config(g1)
    T = 6
    q = np.tile(g1.default_qpos(), (T, 1))
    tg = _targets_from_robot(g1, cfg, q)
    feet = [i for i, b in enumerate(cfg.bodies) if b.frame.endswith("_foot")]
    wrists = [i for i, b in enumerate(cfg.bodies) if "wrist" in b.body]
    tg.pos[:, feet, 2] += np.linspace(0.0, 0.9, T)[:, None]  # knees to the chest and beyond
    tg.pos[:, wrists, 0] -= 1.0  # hands far behind the back
    out = solve_dls(g1, cfg, tg, fps=50.0)
    dof = out[:, g1.qpos_adr]
    lo, hi = g1.joint_limits_rad.T
    assert np.all(dof >= lo - 1e-9) and np.all(dof <= hi + 1e-9)
    assert np.all(np.abs(np.diff(dof, axis=0)) * 50.0 <= g1.velocity_limit_rad_s * (1 + 1e-9))
    assert (
        np.isclose(dof, lo).any()
        or np.isclose(dof, hi).any()
        or (np.abs(np.diff(dof, axis=0)) * 50.0 >= g1.velocity_limit_rad_s * 0.999).any()
    )


def test_solve_keeps_only_improving_steps_and_stops_on_the_tolerance(g1):
    """Every stage ends no worse than it started (the final step is kept only if it lowers the cost),
    and a frame already at its optimum takes no step."""
    from wmlabel.retarget import ik

    cfg = default_config(g1)
    q = np.tile(g1.default_qpos(), (3, 1))
    q[:, 2] += 0.3
    tg = _targets_from_robot(g1, cfg, q)
    pb = ik._Problem(g1, cfg, 30.0)
    floor = ik._Floor(g1, pb.m, cfg.floor_weight)
    stages = ik._stages(cfg, pb.body_ids, pb.nv)
    from wmlabel.rotations import quat_from_matrix

    lo, hi = pb.bounds(None)
    fr = ik._Frame(tg.pos[0], quat_from_matrix(tg.rot[0]), np.zeros(2), lo, hi, None, np.zeros(pb.nv), None)
    rng = np.random.default_rng(1)
    for _ in range(3):
        start = q[0].copy()
        start[g1.qpos_adr] += rng.normal(scale=0.3, size=g1.num_dof)
        start[g1.qpos_adr] = np.clip(start[g1.qpos_adr], lo[3:], hi[3:])
        c0 = ik._Evaluation(pb, floor, stages[1], fr, start).cost
        for n_it in (1, 2, 5):
            out, ev = ik._solve_stage(pb, floor, stages[1], fr, start.copy(), n_it, [0])
            assert ik._Evaluation(pb, floor, stages[1], fr, out).cost == pytest.approx(ev.cost, rel=1e-12)
            assert ev.cost <= c0
    counter = [0]
    ik._solve_stage(pb, floor, stages[1], fr, q[0].copy(), 10, counter)
    assert counter[0] <= 2  # at the optimum: one evaluation, one rejected or negligible step


def test_sole_point_jacobian_from_the_foot_jacobians_equals_mujocos(g1):
    """The sole points' z Jacobian built from the feet's body Jacobians (the fast path) is MuJoCo's mj_jac."""
    from wmlabel.retarget import ik
    from wmlabel.rotations import quat_from_matrix

    cfg = default_config(g1)
    q = g1.default_qpos().copy()
    rng = np.random.default_rng(3)
    q[g1.qpos_adr] += rng.normal(scale=0.2, size=g1.num_dof)
    q[3:7] = [0.96, 0.1, -0.2, 0.15]
    q[3:7] /= np.linalg.norm(q[3:7])
    q[2] = 0.2  # deep enough that many sole points are under the floor
    tg = _targets_from_robot(g1, cfg, np.tile(q, (2, 1)))
    pb = ik._Problem(g1, cfg, 30.0)
    floor = ik._Floor(g1, pb.m, cfg.floor_weight)
    S = ik._stages(cfg, pb.body_ids, pb.nv)[1]
    lo, hi = pb.bounds(None)
    fr = ik._Frame(tg.pos[0], quat_from_matrix(tg.rot[0]), np.ones(2), lo, hi, None, np.zeros(pb.nv), None)
    ev = ik._Evaluation(pb, floor, S, fr, q)
    assert len(ev.pts) >= 4
    ik._normal_equations(pb, floor, S, fr, ev)  # fills the body Jacobians at q
    fast = floor.jacobian(pb.m, pb.d, ev.pts, S)
    slow = floor.jacobian(pb.m, pb.d, ev.pts)
    np.testing.assert_allclose(fast, slow, atol=1e-10)
    assert np.abs(slow).max() > 0.1


def test_soft_joint_limits_stop_a_joint_at_the_band_edge_over_frames(g1):
    """An elbow driven linearly through its upper limit: without the soft band it runs into the hard bound and
    halts in one frame; with it, it stops near the band's inner edge (limit_margin_rad short of the limit),
    decelerating over more than one frame (a smaller largest second difference)."""
    import dataclasses

    cfg = default_config(g1)
    T, fps = 40, 30.0
    j = list(g1.joint_names).index("left_elbow")
    lo, hi = g1.joint_limits_rad[j]
    q = np.tile(g1.default_qpos(), (T, 1))
    q[:, g1.qpos_adr[j]] = np.linspace(hi - 0.6, hi + 0.4, T)  # the targets' elbow goes 0.4 rad past the limit
    tg = _targets_from_robot(g1, cfg, q)
    elbow, second = {}, {}
    for w in (0.0, cfg.limit_weight):
        out = solve_dls(g1, dataclasses.replace(cfg, limit_weight=w), tg, fps=fps)
        elbow[w] = out[:, g1.qpos_adr[j]]
        assert np.all(elbow[w] <= hi + 1e-9) and np.all(elbow[w] >= lo - 1e-9)
        second[w] = float(np.abs(np.diff(elbow[w][5:], 2)).max())  # past the first frames' start-up
    assert cfg.limit_weight > 0 and cfg.limit_margin_rad > 0
    assert elbow[0.0].max() == pytest.approx(hi)
    assert elbow[cfg.limit_weight].max() < hi - 0.5 * cfg.limit_margin_rad
    assert second[cfg.limit_weight] < 0.8 * second[0.0]
