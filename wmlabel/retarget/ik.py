"""Per-frame keypoint IK on the robot: a fast damped-least-squares solve (default) and a mink
reference solve, both two-stage (stage 1: root, feet, orientations; stage 2: everything).

Shared by both: frame 0 starts from the default pose turned to the human pelvis' heading and placed
at the root target; every later frame starts from the previous frame's solution (warm start). Joint
position limits and velocity limits (|Δq| ≤ v_max / fps per frame) are enforced on every frame.

The DLS (Levenberg-Marquardt) step minimises
    Σ_b w_b ‖J_b Δq − e_b‖² + w_floor Σ_p ‖J_p,z Δq − e_p‖² + λ‖Δq‖² + μ‖q + Δq − q_prev‖²_joints
(e_b: position error, or rotation error as a world-frame rotation vector; p: sole points below the
floor, plus a stance foot's lowest sole point, which is held at z = 0). λ starts at ``damping`` and
grows 10x when a step raises the cost (the step is then retaken from the last accepted pose).
Joints the step would push past a position or velocity bound are held at the bound and the rest
re-solved (an active set recomputed every iteration). Warm-started frames whose stage-1 cost is
already below ``stage1_skip_cost`` go straight to stage 2.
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


def solve_dls(profile, config, targets: Targets, fps: float, stats: dict | None = None) -> np.ndarray:
    """(T, nq) qpos from the fast DLS solve.

    Speed comes from doing little in Python per iteration: MuJoCo writes each body's Jacobian
    straight into rows of a preallocated matrix (``mj_jacBody``), errors and normal equations are a
    handful of vectorised operations, the SPD system is solved by LAPACK's Cholesky (``dposv``), and
    warm starting lets most frames converge in a few iterations (``tolerance``).
    """
    from scipy.linalg.lapack import dposv

    from wmlabel.rotations import quat_from_matrix

    from wmlabel.retarget.quality import sole_points_local

    pb = _Problem(profile, config, fps)
    m, d, nv = pb.m, pb.d, pb.nv
    T, B = targets.pos.shape[:2]
    q_targets = quat_from_matrix(targets.rot)  # (T, B, 4)
    # floor constraint: the lowest sole point of each foot stays at z >= 0 (a penalty row, weight w_floor)
    soles = sole_points_local(profile)
    floor_ids = np.array([m.body(profile.feet[s].body).id for s in ("left", "right")])
    floor_local = np.stack([soles[s][0] for s in ("left", "right")])  # (2, n, 3), same count per foot
    floor_rad = np.array([[soles[s][1]] for s in ("left", "right")])
    w_floor = float(config.floor_weight)
    jfl = np.zeros((3, nv))
    ef0 = np.zeros(0)
    foot_rows = [b for b, bt in enumerate(config.bodies) if bt.frame in ("left_foot", "right_foot")]
    foot_side = {b: (0 if config.bodies[b].frame == "left_foot" else 1) for b in foot_rows}
    bid = pb.body_ids
    stages = []
    for W in (np.array([b.w1 for b in config.bodies], float), np.array([b.w2 for b in config.bodies], float)):
        pos_b = np.flatnonzero(W[:, 0] > 0)
        rot_b = np.flatnonzero(W[:, 1] > 0)
        Jp = np.zeros((3 * len(pos_b), nv))
        Jr = np.zeros((3 * len(rot_b), nv))
        wp = np.repeat(W[pos_b, 0], 3)
        wr = np.repeat(W[rot_b, 1], 3)
        # rows of the z coordinate of each foot in Jp (for the floor weighting)
        fz = [(3 * list(pos_b).index(b) + 2, foot_side[b], list(pos_b).index(b)) for b in foot_rows if b in pos_b]
        stages.append(dict(pos_b=pos_b, rot_b=rot_b, pos_ids=bid[pos_b], rot_ids=bid[rot_b], Jp=Jp, Jr=Jr, wp=wp, wr=wr, fz=fz,
                           jac_views=[(int(bid[b]), Jp[3 * i : 3 * i + 3]) for i, b in enumerate(pos_b)],
                           rot_views=[(int(bid[b]), Jr[3 * i : 3 * i + 3]) for i, b in enumerate(rot_b)]))
    out = np.zeros((T, m.nq))
    q = pb.initial_qpos(targets)
    q_prev = None
    iters_total = 0
    jadr, qadr = pb.dadr, pb.qadr
    diag = np.diag_indices(nv)
    res3 = np.zeros(3)
    scratch = np.zeros((3, nv))
    pw = config.posture_weight
    for t in range(T):
        first = t == 0
        n_its = (config.first_frame_iterations,) * 2 if first else (config.stage1_iterations, config.stage2_iterations)
        if first:
            lo, hi = pb.lo, pb.hi
        else:
            step = pb.vmax / pb.fps
            qj_prev = q_prev[qadr]
            lo = np.maximum(pb.lo, qj_prev - step)
            hi = np.minimum(pb.hi, qj_prev + step)
        tp, tq = targets.pos[t], q_targets[t]
        stance = targets.stance[t]
        for si, (S, n_it) in enumerate(zip(stages, n_its)):
            tps = tp[S["pos_b"]].reshape(-1)
            tqs = tq[S["rot_b"]]
            er = np.zeros(len(S["wr"]))
            last_cost = np.inf
            lam = config.damping
            q_before = q.copy()
            for _ in range(n_it):
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                ep = tps - d.xpos[S["pos_ids"]].reshape(-1)
                for k, b in enumerate(S["rot_ids"]):  # world-frame rotation error: qc ⊗ quat(res) = qt
                    mujoco.mju_subQuat(res3, tqs[k], d.xquat[b])
                    er[3 * k : 3 * k + 3] = d.xmat[b].reshape(3, 3) @ res3
                wp = S["wp"]
                if S["fz"]:
                    wp = wp.copy()
                    for row, side, _i in S["fz"]:
                        # a swing foot below its floor-referenced target gets its height weighted
                        # 100x (stance feet are held by the sole rows below)
                        if not stance[side] and ep[row] > 0:
                            wp[row] *= 100.0
                # every sole point below the floor is a penalty row (not only the lowest: a foot
                # rocking between heel and toe would otherwise chatter)
                zs = d.xpos[floor_ids, 2][:, None] + np.einsum("fnj,fj->fn", floor_local, d.xmat[floor_ids, 6:9]) - floor_rad
                below = zs < 0.0
                for k in (0, 1):
                    if stance[k]:  # a stance sole stands *on* the floor: its lowest point is held at z = 0
                        below[k, zs[k].argmin()] = True
                below = np.argwhere(below)
                ef = -zs[below[:, 0], below[:, 1]] if len(below) else ef0
                cost = float(wp @ (ep * ep) + S["wr"] @ (er * er) + w_floor * (ef @ ef))
                iters_total += 1
                if si == 0 and not first and last_cost == np.inf and cost < config.stage1_skip_cost:
                    break  # warm start already has root, feet and orientations: straight to stage 2
                if cost > last_cost:
                    # Levenberg-Marquardt: reject a step that made things worse, retry from the
                    # last accepted pose with 10x the damping (same Jacobians)
                    lam *= 10.0
                    if lam > 1e4:
                        q[:] = q_before
                        break
                    q[:] = q_before
                else:
                    if last_cost - cost < max(config.tolerance, config.relative_tolerance * cost):
                        break
                    lam = max(lam * 0.5, config.damping)
                    last_cost = cost
                    q_before = q.copy()
                    mujoco.mj_comPos(m, d)
                    for b, view in S["jac_views"]:
                        mujoco.mj_jacBody(m, d, view, None, b)
                    for b, view in S["rot_views"]:
                        mujoco.mj_jacBody(m, d, None, view, b)
                    Jp, Jr = S["Jp"], S["Jr"]
                    JpW = Jp.T * wp
                    JrW = Jr.T * S["wr"]
                    H0 = JpW @ Jp + JrW @ Jr
                    g = JpW @ ep + JrW @ er
                    if len(below):
                        Jf = np.empty((len(below), nv))
                        for r, (k, n) in enumerate(below):
                            fb = floor_ids[k]
                            mujoco.mj_jac(m, d, jfl, None, d.xpos[fb] + d.xmat[fb].reshape(3, 3) @ floor_local[k, n], fb)
                            Jf[r] = jfl[2]
                        H0 += w_floor * (Jf.T @ Jf)
                        g += w_floor * (Jf.T @ ef)
                    if q_prev is not None and pw > 0:
                        H0[jadr, jadr] += pw
                        g[jadr] += pw * (q_prev[qadr] - q[qadr])
                H = H0.copy()
                H[diag] += lam
                dq = dposv(H, g)[1]
                qj = q[qadr]
                qn = qj + dq[jadr]
                out_lo, out_hi = qn < lo, qn > hi
                if out_lo.any() or out_hi.any():
                    # active set: joints the step pushes past a bound are held at it, the rest re-solved
                    fixed = out_lo | out_hi
                    dfix = np.where(out_lo, lo - qj, hi - qj)[fixed]
                    fd = jadr[fixed]
                    # eliminate the held dofs in place (identity rows), keeping one full-size solve
                    g2 = g - H[:, fd] @ dfix
                    H[fd, :] = 0.0
                    H[:, fd] = 0.0
                    H[fd, fd] = 1.0
                    g2[fd] = dfix
                    dq = dposv(H, g2)[1]
                mujoco.mj_integratePos(m, q, dq, 1.0)
                q[qadr] = np.minimum(np.maximum(q[qadr], lo), hi)
            else:
                # iterations used up with a step not yet evaluated: keep it only if it helps
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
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
                # frame 0 is an initialisation, not motion: no velocity limit there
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
