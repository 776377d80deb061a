"""Per-frame keypoint IK on the robot: a fast damped-least-squares solve (default) and a mink
reference solve, both two-stage (stage 1: root, feet, orientations; stage 2: everything).

Shared by both: frame 0 starts from the default pose turned to the human pelvis' heading and placed
at the root target; every later frame starts from the previous frame's solution (warm start). Joint
position limits and velocity limits (|Δq| ≤ v_max / fps per frame) are enforced on every frame.

The DLS step minimises Σ_b w_b ‖J_b Δq − e_b‖² + λ‖Δq‖² + μ‖q + Δq − q_prev‖²_joints over the
free joints (e_b: position error, or rotation error as a world-frame rotation vector); joints that
hit a position or velocity bound are clamped and frozen for the remaining iterations of the frame.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wmlabel.retarget.targets import Targets


class _Problem:
    def __init__(self, profile, config, fps: float):
        self.m = profile.model
        self.d = mujoco.MjData(self.m)
        self.cfg = config
        self.fps = float(fps)
        self.nv = self.m.nv
        self.body_ids = np.array([self.m.body(b.body).id for b in config.bodies])
        self.qadr = np.asarray(profile.qpos_adr)
        self.dadr = np.asarray(profile.dof_adr)
        self.lo = profile.joint_limits_rad[:, 0].copy()
        self.hi = profile.joint_limits_rad[:, 1].copy()
        self.vmax = np.asarray(profile.velocity_limit_rad_s, dtype=float)
        self.q0 = profile.default_qpos().copy()
        self.jacp = np.zeros((3, self.nv))
        self.jacr = np.zeros((3, self.nv))

    def initial_qpos(self, targets: Targets) -> np.ndarray:
        q = self.q0.copy()
        pel = [i for i, b in enumerate(self.cfg.bodies) if b.frame == "pelvis"]
        R = targets.rot[0, pel[0]] if pel else np.eye(3)
        yaw = np.arctan2(R[1, 0], R[0, 0])  # heading only: a subject facing away must not break the solve
        q[3:7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        root = [i for i, b in enumerate(self.cfg.bodies) if b.body == self.m.body(1).name]
        if root:
            q[:3] = targets.pos[0, root[0]]
        return q


def _rot_err(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R to R_target."""
    E = R_target @ R.T
    c = np.clip((np.trace(E) - 1.0) * 0.5, -1.0, 1.0)
    v = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    th = np.arccos(c)
    if th < 1e-6:
        return 0.5 * v
    if th > np.pi - 1e-4:  # near 180°: axis from the symmetric part
        w, V = np.linalg.eigh(E + E.T)
        return th * V[:, -1]
    return v * (th / (2.0 * np.sin(th)))


def solve_dls(profile, config, targets: Targets, fps: float, stats: dict | None = None) -> np.ndarray:
    """(T, nq) qpos from the fast DLS solve."""
    pb = _Problem(profile, config, fps)
    m, d, nv = pb.m, pb.d, pb.nv
    T, B = targets.pos.shape[:2]
    W1 = np.array([b.w1 for b in config.bodies], dtype=float)
    W2 = np.array([b.w2 for b in config.bodies], dtype=float)
    out = np.zeros((T, m.nq))
    q = pb.initial_qpos(targets)
    q_prev = None
    iters_total = 0
    jadr = pb.dadr  # joint dofs in profile order
    foot_b = {b for b, bt in enumerate(config.bodies) if bt.frame in ("left_foot", "right_foot")}
    foot_side = {b: (0 if config.bodies[b].frame == "left_foot" else 1) for b in foot_b}
    Jbuf = np.zeros((6 * B, nv))
    ebuf = np.zeros(6 * B)
    wbuf = np.zeros(6 * B)
    for t in range(T):
        first = t == 0
        stage_plan = ((W1, config.first_frame_iterations), (W2, config.first_frame_iterations)) if first else ((W1, config.stage1_iterations), (W2, config.stage2_iterations))
        if first:
            lo, hi = pb.lo, pb.hi
        else:
            step = pb.vmax / pb.fps
            qj_prev = q_prev[pb.qadr]
            lo = np.maximum(pb.lo, qj_prev - step)
            hi = np.minimum(pb.hi, qj_prev + step)
        free = np.ones(nv, dtype=bool)
        for W, n_it in stage_plan:
            active = np.flatnonzero((W[:, 0] > 0) | (W[:, 1] > 0))
            last_cost = np.inf
            for _ in range(n_it):
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                n = 0
                cost = 0.0
                for b in active:
                    bid = pb.body_ids[b]
                    mujoco.mj_jacBody(m, d, pb.jacp, pb.jacr, bid)
                    wp, wr = W[b]
                    if wp > 0:
                        e = targets.pos[t, b] - d.xpos[bid]
                        Jbuf[n : n + 3] = pb.jacp
                        ebuf[n : n + 3] = e
                        wbuf[n : n + 3] = wp
                        if b in foot_b and (targets.stance[t, foot_side[b]] or e[2] > 0):
                            # the floor is a hard-ish bound: a stance foot, or a foot below its
                            # floor-referenced target, gets its height weighted 100x
                            wbuf[n + 2] = 100.0 * wp
                        cost += wbuf[n : n + 3] @ (e * e)
                        n += 3
                    if wr > 0:
                        e = _rot_err(targets.rot[t, b], d.xmat[bid].reshape(3, 3))
                        Jbuf[n : n + 3] = pb.jacr
                        ebuf[n : n + 3] = e
                        wbuf[n : n + 3] = wr
                        cost += wr * (e @ e)
                        n += 3
                iters_total += 1
                if last_cost - cost < config.tolerance * max(cost, 1e-12) and last_cost - cost < config.tolerance:
                    break
                last_cost = cost
                J, e, w = Jbuf[:n], ebuf[:n], wbuf[:n]
                Jw = J * w[:, None]
                H = J.T @ Jw
                g = Jw.T @ e
                H[np.diag_indices(nv)] += config.damping
                if q_prev is not None and config.posture_weight > 0:
                    H[jadr, jadr] += config.posture_weight
                    g[jadr] += config.posture_weight * (q_prev[pb.qadr] - q[pb.qadr])
                fi = np.flatnonzero(free)
                dq = np.zeros(nv)
                dq[fi] = np.linalg.solve(H[np.ix_(fi, fi)], g[fi])
                mujoco.mj_integratePos(m, q, dq, 1.0)
                qj = q[pb.qadr]
                clamped = np.clip(qj, lo, hi)
                hit = clamped != qj
                if hit.any():
                    q[pb.qadr] = clamped
                    free[jadr[hit]] = False
        q[3:7] /= np.linalg.norm(q[3:7])
        out[t] = q
        q_prev = q.copy()
    if stats is not None:
        stats["iterations"] = iters_total
    return out


def solve_mink(profile, config, targets: Targets, fps: float, stats: dict | None = None, max_iterations: int | None = None, tol: float = 1e-6) -> np.ndarray:
    """(T, nq) qpos from the reference solve: mink FrameTasks (daqp), two stages, each iterated until
    the error stops dropping (``tol``) or ``max_iterations``; ConfigurationLimit and VelocityLimit
    passed as ``limits=`` (by keyword), then the per-frame velocity box applied like the DLS path."""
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
            tk = mink.FrameTask(bt.body, "body", position_cost=w[0], orientation_cost=w[1], lm_damping=1.0)
            tasks.append(tk)
    dt = 1.0 / fps
    n_max = max_iterations or config.mink_max_iterations
    out = np.zeros((T, m.nq))
    q = pb.initial_qpos(targets)
    conf.update(q)
    q_prev = None
    total = 0
    for t in range(T):
        for b in range(B):
            se3 = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(targets.rot[t, b]), targets.pos[t, b])
            tasks1[b].set_target(se3)
            tasks2[b].set_target(se3)
        for tasks in (tasks1, tasks2):
            act = [tk for tk, bt in zip(tasks, config.bodies) if np.any(np.asarray(tk.cost) > 0)]
            prev = np.inf
            for _ in range(n_max if t else max(n_max, 200)):
                err = sum(float(np.linalg.norm(tk.compute_error(conf) * tk.cost)) for tk in act)
                total += 1
                if prev - err < tol:
                    break
                prev = err
                vel = mink.solve_ik(conf, act, dt, solver="daqp", damping=config.mink_damping, limits=limits if t else limits[:1])
                conf.integrate_inplace(vel, dt)
        q = conf.q.copy()
        if q_prev is not None:
            step = pb.vmax / pb.fps
            qp = q_prev[pb.qadr]
            q[pb.qadr] = np.clip(q[pb.qadr], np.maximum(pb.lo, qp - step), np.minimum(pb.hi, qp + step))
        q[pb.qadr] = np.clip(q[pb.qadr], pb.lo, pb.hi)
        conf.update(q)
        out[t] = q
        q_prev = q.copy()
    if stats is not None:
        stats["iterations"] = total
    return out
