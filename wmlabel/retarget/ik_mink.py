"""The reference solve through mink (``--method mink``): the same targets, stages, temporal prior and
per-frame bounds as the fast DLS path of :mod:`wmlabel.retarget.ik`, with mink's QP (daqp) per step."""

from __future__ import annotations

import numpy as np

from wmlabel.retarget.ik import _Problem
from wmlabel.retarget.targets import Targets


def solve_mink(
    profile,
    config,
    targets: Targets,
    fps: float,
    stats: dict | None = None,
    max_iterations: int | None = None,
    tol: float = 1e-6,
) -> np.ndarray:
    """(T, nq) qpos from the reference solve: mink FrameTasks (daqp), two stages, each iterated until
    the error stops dropping (``tol``) or ``max_iterations``; ConfigurationLimit and VelocityLimit
    passed as ``limits=`` (by keyword). The temporal prior of the DLS path is a PostureTask toward the
    constant-velocity prediction q̂_t (mink weighs a task by cost², so its cost is 10·sqrt(P) for the
    DLS path's P, matching the ratio of the frame tasks' costs to the DLS weights); each frame starts
    from q̂_t and ends inside the same per-frame bounds (joint velocity box, root speed bound)."""
    import mink

    pb = _Problem(profile, config, fps)
    m = pb.m
    T, B = targets.pos.shape[:2]
    conf = mink.Configuration(m)
    names = list(profile.joint_names)
    limits = [mink.ConfigurationLimit(m), mink.VelocityLimit(m, {n: float(v) for n, v in zip(names, pb.vmax)})]
    tasks1, tasks2 = [], []
    for bt in config.bodies:
        for tasks, w in ((tasks1, bt.w1), (tasks2, bt.w2)):
            tasks.append(mink.FrameTask(bt.body, "body", position_cost=w[0], orientation_cost=w[1], lm_damping=1.0))
    root_speed = targets.root_speed_max_m_s if targets.root_speed_max_m_s is not None else np.full((T, 3), np.inf)
    dt = 1.0 / fps
    n_max = max_iterations or config.mink_max_iterations
    out = np.zeros((T, m.nq))
    conf.update(pb.initial_qpos(targets))
    total = 0
    for t in range(T):
        for b in range(B):
            se3 = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(targets.rot[t, b]), targets.pos[t, b])
            tasks1[b].set_target(se3)
            tasks2[b].set_target(se3)
        q1 = out[t - 1] if t >= 1 else None
        ref, w_prior = pb.prior(q1, out[t - 2] if t >= 2 else None)
        lo, hi = pb.bounds(q1, root_speed[t])
        extra = []
        if ref is not None:
            posture = mink.PostureTask(m, cost=10.0 * np.sqrt(w_prior))
            posture.set_target(ref)
            extra = [posture]
            q = ref.copy()
            q[pb.bq] = np.clip(q[pb.bq], lo, hi)
            conf.update(q)
        for tasks in (tasks1, tasks2):
            act = [tk for tk in tasks if np.any(np.asarray(tk.cost) > 0)]
            prev = np.inf
            for _ in range(n_max if t else max(n_max, 200)):
                err = sum(float(np.linalg.norm(tk.compute_error(conf) * tk.cost)) for tk in act)
                total += 1
                if prev - err < tol:
                    break
                prev = err
                # frame 0 is an initialisation, not motion: no velocity limit there
                vel = mink.solve_ik(
                    conf,
                    act + extra,
                    dt,
                    solver="daqp",
                    damping=config.mink_damping,
                    limits=limits if t else limits[:1],
                )
                conf.integrate_inplace(vel, dt)
        q = conf.q.copy()
        q[pb.bq] = np.clip(q[pb.bq], lo, hi)
        q[3:7] /= np.linalg.norm(q[3:7])
        conf.update(q)
        out[t] = q
    if stats is not None:
        stats["iterations"] = total
    return out
