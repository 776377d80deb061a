"""wmlabel.robots.kinematics: the one kinematic replay, against MuJoCo's own per-frame calls."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wmlabel.robots.kinematics import (
    collision_geom_ids,
    geom_points,
    pose,
    replay,
    replay_motion,
    sole_geom_ids,
    sole_points,
)


def _moving_qpos(profile, T=12, seed=0):
    rng = np.random.default_rng(seed)
    m = profile.model
    q = np.tile(m.qpos0, (T, 1))
    q[:, 2] = profile.default_root_height_m
    q[:, 7:] += rng.uniform(-0.3, 0.3, size=(T, m.nq - 7))
    yaw = np.linspace(0.0, 1.0, T)
    q[:, 3], q[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    return q


def test_replay_equals_mujoco_frame_by_frame(g1):
    m = g1.model
    q = _moving_qpos(g1)
    geoms = collision_geom_ids(m)
    rep = replay(m, q, geoms=geoms)
    d = mujoco.MjData(m)
    for t in range(len(q)):
        d.qpos[:] = q[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        assert np.allclose(rep.body_pos_m[t], d.xpos) and np.allclose(rep.body_rot[t], d.xmat.reshape(-1, 3, 3))
        assert np.allclose(rep.geom_pos_m[t], d.geom_xpos[geoms])
        assert np.allclose(rep.com_m[t], d.subtree_com[0])  # the whole robot's CoM
    assert rep.body_pos_m.shape == (len(q), m.nbody, 3) and rep.num_frames == len(q)


def test_bodies_by_name_and_orientations(g1):
    q = _moving_qpos(g1)
    rep = replay(g1.model, q)
    assert rep.body_pos("pelvis").shape == (len(q), 3)
    both = rep.body_pos(["left_ankle_roll_link", "torso_link"])
    assert both.shape == (len(q), 2, 3) and np.array_equal(both[:, 1], rep.body_pos("torso_link"))
    assert np.allclose(rep.body_quat_wxyz("pelvis"), q[:, 3:7])  # the free joint's quaternion is the pelvis'
    with pytest.raises(KeyError, match="no_such_body"):
        rep.body_pos("no_such_body")


def test_each_frame_hook_sees_the_posed_data(g1):
    q = _moving_qpos(g1, T=5)
    seen = []
    replay(g1.model, q, each_frame=lambda t, d: seen.append((t, d.xpos[1].copy())))
    assert [t for t, _ in seen] == list(range(5))
    assert np.allclose([p for _, p in seen], q[:, :3])  # pelvis origin = root position


def test_pose_sets_one_frame(g1):
    m = g1.model
    d = mujoco.MjData(m)
    q = _moving_qpos(g1, T=1)[0]
    assert np.allclose(pose(m, d, q).xpos, replay(m, q[None]).body_pos_m[0])


def test_geom_points_and_soles(g1):
    from conftest import standing_motion

    m = g1.model
    ids = collision_geom_ids(m)
    rep = replay_motion(g1, standing_motion(g1, num_frames=3), geoms=ids)
    pts = geom_points(m, rep, samples_per_capsule=5)
    caps = pts.geom_is_capsule
    assert len(pts.radius_m) == 5 * caps.sum() + (~caps).sum()
    g = int(np.flatnonzero(caps)[0])
    ends = pts.ends_m[0, g]
    assert np.isclose(np.linalg.norm(ends[1] - ends[0]), 2 * m.geom_size[ids[g], 1])  # capsule axis length
    soles = sole_points(g1, rep)
    assert set(soles) == set(sole_geom_ids(g1)) == {"left", "right"}
    for side, (p, r) in soles.items():
        low = (p[..., 2] - r).min(axis=1)
        assert np.all(np.abs(low - low[0]) < 1e-12) and -0.05 < low[0] < 0.05, side  # standing: soles at the floor
    with pytest.raises(KeyError, match="were not replayed"):
        sole_points(g1, replay(m, rep_qpos(g1)))


def rep_qpos(profile):
    return _moving_qpos(profile, T=2)


def test_sole_points_are_the_sole_capsules_ends(g1):
    m = g1.model
    q = _moving_qpos(g1, T=4, seed=3)
    ids = sorted({g for v in sole_geom_ids(g1).values() for g in v})
    soles = sole_points(g1, replay(m, q, geoms=ids))
    d = mujoco.MjData(m)
    for t in range(len(q)):
        pose(m, d, q[t])
        for side, gids in sole_geom_ids(g1).items():
            ref = []
            for g in gids:
                ax = d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1]
                ref.append(min(d.geom_xpos[g][2] + ax[2], d.geom_xpos[g][2] - ax[2]) - m.geom_size[g, 0])
            p, r = soles[side]
            assert np.isclose((p[t, :, 2] - r).min(), min(ref)), (side, t)
