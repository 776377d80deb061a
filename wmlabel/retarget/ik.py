"""Per-frame keypoint IK on the robot: a fast damped-least-squares solve (default) and a mink
reference solve, both two-stage (stage 1: root, feet, orientations; stage 2: everything).

Shared by both: frame 0 starts from the default pose turned to the human pelvis' heading and placed
at the root target and is solved to convergence; every later frame starts from the constant-velocity
prediction of the two frames before it. Joint position limits and velocity limits
(|Δq| ≤ v_max / fps per frame) are enforced on every frame.

The DLS (Levenberg-Marquardt) solve of frame t minimises, over the configuration q (tangent steps Δq),

    Σ_b w_b ‖e_b(q)‖² + w_floor Σ_p s_p z_p(q)² + ‖q ⊖ q̂_t‖²_P + λ‖Δq‖²

* e_b: position error, or rotation error as a world-frame rotation vector, of each mapped body;
* p: sole points below the floor (s_p = 1), plus a contact foot's lowest sole point held at z = 0
  (s_p = the foot's contact weight);
* the temporal prior: q̂_t = q_{t−1} ⊕ α (q_{t−1} ⊖ q_{t−2}) with α = a / (a + v) and P = (a + v)
  per dof is exactly a‖q − (2q_{t−1} − q_{t−2})‖² + v‖q − q_{t−1}‖² (an acceleration prior plus a
  velocity prior) up to a constant. It acts in the directions the targets leave free and keeps the
  solution coherent in time without pulling the targeted keypoints. a and v scale with fps² and fps
  so the smoothing time is the same at every frame rate (critically damped for v = 2·sqrt(a·w));
* λ: Levenberg-Marquardt damping, raised 10× on a step that does not lower the cost.

Only steps that lower the cost are kept; a stage stops when the cost drops by less than
``tolerance`` + ``relative_tolerance`` · cost, or after its iteration cap. Joints a step would push
past a position or velocity bound are held at the bound and the rest re-solved (an active set).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.linalg.lapack import dposv

from wmlabel.retarget.ik_soles import SoleRows as _Floor
from wmlabel.retarget.targets import Targets
from wmlabel.rotations import quat_from_matrix

#: frame rate at which ``accel_weight`` / ``velocity_weight`` are given (they scale with fps², fps)
PRIOR_REFERENCE_FPS = 30.0


class _Problem:
    """The robot model, its limits and the solver scratch shared by every frame."""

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
        # bounded coordinates: the root translation (world frame, its dofs are 0..2) and every joint
        self.bq = np.r_[0:3, self.qadr]
        self.bd = np.r_[0:3, self.dadr]
        self.q0_joints = self.q0[self.qadr].copy()
        self.diag = np.arange(self.nv) * (self.nv + 1)  # flat indices of an (nv, nv) matrix's diagonal
        self.rest_diag = np.zeros(self.nv)
        self.set_rest_weight(config.first_frame_rest_weight)
        # the soft joint-limit band: within limit_margin_rad of a limit a joint's cost rises quadratically
        margin = np.minimum(config.limit_margin_rad, 0.25 * (self.hi - self.lo))
        self.soft_lo, self.soft_hi = self.lo + margin, self.hi - margin
        self.limit_weight = float(config.limit_weight)
        self.res3 = np.empty(3)
        self.no_bound = np.full(3, np.inf)

    def set_rest_weight(self, weight: float) -> None:
        """The pull toward the default pose (per rad², every joint) of the frames solved from now on."""
        self.rest_weight = float(weight)
        self.rest_diag[self.dadr] = self.rest_weight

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

    def bounds(self, q_prev: np.ndarray | None, root_speed_m_s=np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the next frame on the bounded coordinates (root translation, then the joints):
        the joint position limits narrowed to q_prev ± v_max / fps, the root within
        ``root_speed_m_s`` / fps (scalar or per world axis) of its previous position."""
        if q_prev is None:
            return np.concatenate([-self.no_bound, self.lo]), np.concatenate([self.no_bound, self.hi])
        step = self.vmax / self.fps
        qj = q_prev[self.qadr]
        r = root_speed_m_s / self.fps
        return (
            np.concatenate([q_prev[:3] - r, np.maximum(self.lo, qj - step)]),
            np.concatenate([q_prev[:3] + r, np.minimum(self.hi, qj + step)]),
        )

    def prior(self, q1: np.ndarray | None, q2: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray]:
        """The temporal prior's reference configuration q̂ and per-dof weights (nv,), see the module doc."""
        cfg = self.cfg
        r = self.fps / PRIOR_REFERENCE_FPS
        a, v = cfg.accel_weight * r * r, cfg.velocity_weight * r
        if q1 is None or a + v <= 0:
            return None, np.zeros(self.nv)
        ref = q1.copy()
        if q2 is not None and a > 0:
            vel = np.zeros(self.nv)
            mujoco.mj_differentiatePos(self.m, vel, 1.0, q2, q1)
            mujoco.mj_integratePos(self.m, ref, vel, a / (a + v))
        else:
            a = 0.0
        w = np.full(self.nv, a + v)
        w[:6] *= cfg.root_prior_scale
        return ref, w


@dataclass
class _Stage:
    """One stage's weighted rows: position then orientation targets of the mapped bodies, stacked in one
    Jacobian ``J`` (views ``Jp`` / ``Jr``) that ``mj_jacBody`` writes straight into."""

    pos_b: np.ndarray
    rot_b: np.ndarray
    pos_ids: np.ndarray
    rot_ids: np.ndarray
    J: np.ndarray  # (3·(P + R), nv)
    Jp: np.ndarray
    Jr: np.ndarray
    w: np.ndarray  # row weights, position rows then orientation rows
    foot_z_rows: list  # (row in the position error, foot side) of each foot's z coordinate
    jac_views: list
    rot_views: list
    anchor_rows: np.ndarray  # the feet's x, y rows (in foot_z_rows order), for the contact anchor
    anchor_sides: np.ndarray
    anchor_bodies: np.ndarray
    # stage 1's row weights on this stage's rows (stage 2 only, when stage 1's bodies are a subset of its own):
    # stage 1's cost of a configuration then comes from the same evaluation
    w1: np.ndarray | None = None
    # rows of the feet's position / rotation Jacobians (for the sole points' Jacobians), None if untracked
    foot_jac_rows: tuple | None = None

    @property
    def n_pos(self) -> int:
        return 3 * len(self.pos_b)


def _stages(config, body_ids: np.ndarray, nv: int) -> list[_Stage]:
    foot_side = {
        b: (0 if bt.frame == "left_foot" else 1)
        for b, bt in enumerate(config.bodies)
        if bt.frame in ("left_foot", "right_foot")
    }
    out = []
    for W in (np.array([b.w1 for b in config.bodies], float), np.array([b.w2 for b in config.bodies], float)):
        pos_b, rot_b = np.flatnonzero(W[:, 0] > 0), np.flatnonzero(W[:, 1] > 0)
        npos = 3 * len(pos_b)
        J = np.zeros((npos + 3 * len(rot_b), nv))
        Jp, Jr = J[:npos], J[npos:]
        fz = [(3 * list(pos_b).index(b) + 2, side) for b, side in foot_side.items() if b in pos_b]
        out.append(
            _Stage(
                pos_b,
                rot_b,
                body_ids[pos_b],
                body_ids[rot_b],
                J,
                Jp,
                Jr,
                np.r_[np.repeat(W[pos_b, 0], 3), np.repeat(W[rot_b, 1], 3)],
                fz,
                [(int(body_ids[b]), Jp[3 * i : 3 * i + 3]) for i, b in enumerate(pos_b)],
                [(int(body_ids[b]), Jr[3 * i : 3 * i + 3]) for i, b in enumerate(rot_b)],
                np.array([r for row, _ in fz for r in (row - 2, row - 1)], dtype=int),
                np.array([side for _, side in fz], dtype=int),
                body_ids[pos_b][[row // 3 for row, _ in fz]] if fz else np.zeros(0, int),
            )
        )
    s1, s2 = out
    if set(s1.pos_b) <= set(s2.pos_b) and set(s1.rot_b) <= set(s2.rot_b):
        W1 = np.array([b.w1 for b in config.bodies], float)
        s2.w1 = np.r_[np.repeat(W1[s2.pos_b, 0], 3), np.repeat(W1[s2.rot_b, 1], 3)]
    for S in out:
        sides = sorted(foot_side.items(), key=lambda kv: kv[1])
        if len(sides) == 2 and all(b in S.pos_b and b in S.rot_b for b, _ in sides):
            S.foot_jac_rows = (
                np.array([3 * list(S.pos_b).index(b) + 2 for b, _ in sides]),
                np.array([S.n_pos + 3 * list(S.rot_b).index(b) for b, _ in sides]),
            )
    return out


@dataclass
class _Frame:
    """What one frame's solve needs: its targets, contact weights, bounds and temporal prior."""

    pos: np.ndarray
    quat: np.ndarray
    contact: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    ref: np.ndarray | None
    w_prior: np.ndarray
    anchor_xy: np.ndarray | None  # (2, 2) previous frame's foot positions (x, y), None at frame 0


class _Evaluation:
    """Residuals and cost of one configuration (kinematics left in ``d`` for the Jacobians); for stage 2,
    also stage 1's target cost of the same configuration (``target_cost_stage1``, None when not available).

    ``w_h`` / ``we``: per target row, the weight in H = Jᵀ diag(w_h) J and the weighted residual in g = Jᵀ we
    (the contact anchor's rows share the feet's x, y Jacobian rows, so they add to those rows)."""

    def __init__(self, pb: _Problem, floor: _Floor, S: _Stage, fr: _Frame, q: np.ndarray):
        m, d = pb.m, pb.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        npos = S.n_pos
        e = np.empty(len(S.w))
        e[:npos] = fr.pos[S.pos_b].reshape(-1) - d.xpos[S.pos_ids].reshape(-1)
        for k, b in enumerate(S.rot_ids):  # world-frame rotation error: qc ⊗ quat(res) = qt, turned to world
            mujoco.mju_subQuat(pb.res3, fr.quat[S.rot_b[k]], d.xquat[b])
            mujoco.mju_rotVecQuat(e[npos + 3 * k : npos + 3 * k + 3], pb.res3, d.xquat[b])
        self.e = e
        w, w1 = S.w, S.w1
        for row, side in S.foot_z_rows:
            # a foot below its height target is lifted 100x harder in swing, fading with contact
            if e[row] > 0 and fr.contact[side] < 1.0:
                if w is S.w:
                    w = w.copy()
                    w1 = w1.copy() if w1 is not None else None
                f = 1.0 + 99.0 * (1.0 - fr.contact[side])
                w[row] *= f
                if w1 is not None:
                    w1[row] *= f
        e2 = e * e
        self.pts, self.ef, self.wf = floor.rows(d, fr.contact)
        shared = float(self.wf @ (self.ef * self.ef))
        self.we = w * e
        self.w_h = w
        c_anchor = fr.contact[S.anchor_sides] if fr.anchor_xy is not None and len(S.anchor_rows) else None
        if c_anchor is not None and c_anchor.any():
            # a contact foot stays where it stood: |p_xy − p_xy(t−1)|² weighted by the contact weight
            wa = np.repeat(pb.cfg.contact_anchor_weight * c_anchor, 2)
            ea = (fr.anchor_xy[S.anchor_sides] - d.xpos[S.anchor_bodies, :2]).reshape(-1)
            shared += float(wa @ (ea * ea))
            self.w_h = w.copy()
            self.w_h[S.anchor_rows] += wa
            self.we[S.anchor_rows] += wa * ea
        self.target_cost = float(w @ e2) + shared
        self.target_cost_stage1 = float(w1 @ e2) + shared if w1 is not None else None
        self.eq = np.zeros(pb.nv)
        if fr.ref is not None:
            mujoco.mj_differentiatePos(m, self.eq, 1.0, q, fr.ref)
        qj = q[pb.qadr]
        self.e_rest = pb.q0_joints - qj
        self.cost = (
            self.target_cost
            + float(fr.w_prior @ (self.eq * self.eq))
            + pb.rest_weight * float(self.e_rest @ self.e_rest)
        )
        self.e_lim = None
        if pb.limit_weight > 0:
            # inside the band next to a limit: the residual back to the band's edge (0 elsewhere)
            e_lim = np.clip(qj, pb.soft_lo, pb.soft_hi) - qj
            if e_lim.any():
                self.e_lim = e_lim
                self.cost += pb.limit_weight * float(e_lim @ e_lim)
        self.feet_xy = d.xpos[floor.ids, :2].copy()  # the next frame's contact anchor


def _normal_equations(pb: _Problem, floor: _Floor, S: _Stage, fr: _Frame, ev: _Evaluation):
    """Gauss-Newton H = Σ Jᵀ W J + P and g = Σ Jᵀ W e + P e_prior at the evaluated configuration."""
    m, d = pb.m, pb.d
    mujoco.mj_comPos(m, d)
    for b, view in S.jac_views:
        mujoco.mj_jacBody(m, d, view, None, b)
    for b, view in S.rot_views:
        mujoco.mj_jacBody(m, d, None, view, b)
    J = S.J
    H = (J.T * ev.w_h) @ J
    g = J.T @ ev.we
    if len(ev.pts):
        Jf = floor.jacobian(m, d, ev.pts, S)
        JfW = Jf.T * ev.wf
        H += JfW @ Jf
        g += JfW @ ev.ef
    H.flat[pb.diag] += fr.w_prior + pb.rest_diag
    g += fr.w_prior * ev.eq
    g[pb.dadr] += pb.rest_weight * ev.e_rest
    if ev.e_lim is not None:
        on = ev.e_lim != 0.0
        H.flat[pb.diag[pb.dadr[on]]] += pb.limit_weight
        g[pb.dadr[on]] += pb.limit_weight * ev.e_lim[on]
    return H, g


def _bounded_step(pb: _Problem, H0, g, lam: float, q: np.ndarray, fr: _Frame) -> np.ndarray:
    """The damped step (H + λI) Δq = g; coordinates it would push past a bound are held at the bound
    and the rest re-solved (the held dofs are eliminated in place, keeping one full-size solve)."""
    H = H0.copy()
    H.flat[pb.diag] += lam
    dq = dposv(H, g)[1]
    qb = q[pb.bq]
    qn = qb + dq[pb.bd]
    out_lo, out_hi = qn < fr.lo, qn > fr.hi
    if out_lo.any() or out_hi.any():
        fixed = out_lo | out_hi
        dfix = np.where(out_lo, fr.lo - qb, fr.hi - qb)[fixed]
        fd = pb.bd[fixed]
        g2 = g - H[:, fd] @ dfix
        H[fd, :] = 0.0
        H[:, fd] = 0.0
        H[fd, fd] = 1.0
        g2[fd] = dfix
        dq = dposv(H, g2)[1]
    return dq


def _solve_stage(
    pb: _Problem,
    floor: _Floor,
    S: _Stage,
    fr: _Frame,
    q: np.ndarray,
    n_it: int,
    counter: list,
    start: _Evaluation | None = None,
) -> tuple[np.ndarray, _Evaluation]:
    """Levenberg-Marquardt from ``q`` (``start``: its evaluation, when already made): only cost-lowering steps
    are kept; stops when the achieved or the predicted decrease falls below the tolerance, when the damping
    runs away (no lowering step exists), or after ``n_it`` steps. → (q, its evaluation)."""
    cfg = pb.cfg
    if start is None:
        best = _Evaluation(pb, floor, S, fr, q)
        counter[0] += 1
    else:
        best = start  # the last configuration evaluated: its kinematics are in ``d`` for the Jacobians
    H, g = _normal_equations(pb, floor, S, fr, best)
    lam = cfg.damping
    for _ in range(n_it):
        dq = _bounded_step(pb, H, g, lam, q, fr)
        # the Gauss-Newton model's predicted decrease: ‖e‖² − ‖e − J Δq‖² = 2 gᵀΔq − Δqᵀ H Δq
        if 2.0 * g @ dq - dq @ H @ dq < cfg.tolerance + cfg.relative_tolerance * best.cost:
            break
        q_new = q.copy()
        mujoco.mj_integratePos(pb.m, q_new, dq, 1.0)
        q_new[3:7] /= np.linalg.norm(q_new[3:7])
        q_new[pb.bq] = np.minimum(np.maximum(q_new[pb.bq], fr.lo), fr.hi)
        ev = _Evaluation(pb, floor, S, fr, q_new)
        counter[0] += 1
        if ev.cost >= best.cost:
            lam = max(lam, 1e-6) * 10.0
            if lam > 1e4:
                break
            continue
        gain = best.cost - ev.cost
        q, best = q_new, ev
        if gain < cfg.tolerance + cfg.relative_tolerance * ev.cost:
            break
        lam = max(lam * 0.3, cfg.damping)
        H, g = _normal_equations(pb, floor, S, fr, best)
    return q, best


def solve_dls(profile, config, targets: Targets, fps: float, stats: dict | None = None) -> np.ndarray:
    """(T, nq) qpos from the fast DLS solve (the objective in the module doc).

    Speed comes from doing little in Python per iteration: MuJoCo writes each body's Jacobian
    straight into rows of a preallocated matrix (``mj_jacBody``), errors and normal equations are a
    handful of vectorised operations, the SPD system is solved by LAPACK's Cholesky (``dposv``), and
    the constant-velocity warm start lets most frames converge in one or two steps.
    """
    pb = _Problem(profile, config, fps)
    floor = _Floor(profile, pb.m, config.floor_weight)
    stages = _stages(config, pb.body_ids, pb.nv)
    q_targets = quat_from_matrix(targets.rot)  # (T, B, 4)
    root_speed = (
        targets.root_speed_max_m_s if targets.root_speed_max_m_s is not None else np.full((len(targets.pos), 3), np.inf)
    )
    contact = targets.contact_weight if targets.contact_weight is not None else targets.stance.astype(float)
    T = len(targets.pos)
    out = np.zeros((T, pb.m.nq))
    q = pb.initial_qpos(targets)
    counter = [0]
    anchor = None
    for t in range(T):
        if t == 1:
            # frame 0 (solved from the default pose) picks the branch with the firmer pull; tracking keeps a weak one
            pb.set_rest_weight(config.rest_weight)
        q1 = out[t - 1] if t >= 1 else None
        q2 = out[t - 2] if t >= 2 else None
        lo, hi = pb.bounds(q1, root_speed[t])
        ref, w_prior = pb.prior(q1, q2)
        fr = _Frame(targets.pos[t], q_targets[t], contact[t], lo, hi, ref, w_prior, anchor)
        if ref is not None:
            q = ref.copy()
            q[pb.bq] = np.clip(q[pb.bq], lo, hi)
        n1, n2 = (
            (config.first_frame_iterations,) * 2 if t == 0 else (config.stage1_iterations, config.stage2_iterations)
        )
        start = None
        if t > 0 and n1 > 0:
            # stage 1 runs only where the warm start leaves its targets off; stage 2's evaluation of the warm
            # start gives stage 1's cost too (and is then stage 2's first evaluation)
            start = _Evaluation(pb, floor, stages[1], fr, q)
            counter[0] += 1
            c1 = start.target_cost_stage1
            if c1 is None:  # stage 1 tracks a body stage 2 does not: evaluate it, then stage 2 again
                c1 = _Evaluation(pb, floor, stages[0], fr, q).target_cost
                start = None
            if c1 >= config.stage1_skip_cost:
                start = None
        if t == 0 or start is None and n1 > 0:
            q, _ = _solve_stage(pb, floor, stages[0], fr, q, n1, counter)
        q, best = _solve_stage(pb, floor, stages[1], fr, q, n2, counter, start)
        q[3:7] /= np.linalg.norm(q[3:7])
        out[t] = q
        anchor = best.feet_xy
    if stats is not None:
        stats["iterations"] = counter[0]
    return out
