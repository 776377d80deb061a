"""N tracking environments behind rsl_rl's ``VecEnv`` (rsl-rl-lib 5.x: TensorDict observation groups).

Physics runs on the CPU, one MuJoCo model copy per environment (domain randomisation changes model
parameters). Three stepping back ends, chosen by ``EnvConfig.stepping``:

* ``"rollout"`` — MuJoCo's threaded ``mujoco.rollout`` (C++ thread pool, no GIL) steps every
  environment ``decimation`` physics steps per call with per-step controls (delay) and pushes;
* ``"threads"`` — a Python thread pool, each thread looping ``mj_step`` over a slice of environments
  (the bindings release the GIL inside ``mj_step``);
* ``"loop"`` — a plain loop in the calling thread.

``"auto"`` picks the back end that ``bench/env.py`` measured fastest on this machine (see docs/env.md).
Everything else (observations, rewards, terminations) is vectorised numpy over environments.

[warp backend] Physics sits behind ``backend.PhysicsBackend`` (issue 13): ``backend="cpu"`` (default) is the
C MuJoCo stepping above (``backend.CpuBackend``), ``backend="warp"`` puts every environment in one batched
MuJoCo Warp model on ``device`` (``warp_backend.WarpBackend``, docs/scale.md); the task code here is shared.
The back end is a constructor argument, not part of ``EnvConfig``: it changes how, not what, is simulated,
so a run trained on Warp is evaluated and played with the C back end (per-environment ``MjData``) by default.

Stage-2 hooks (issue 11): ``torque_gate(env) -> (N, K)`` multiplies the PD torques, τ = τ_PD(a) ⊙ w,
each control step (applied as a gain factor on the servo with the effort range scaled by w too, so
τ = w ⊙ clip(τ_PD, ±effort): the gate acts after the effort clip);
``extra_obs(env) -> (N, extra_obs_dim)`` adds the observation group ``"wm"``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from wmlabel import rotations as rot
from wmlabel.robots import get_profile

from . import observations as obs_mod
from . import terminations as term
from .config import EnvConfig
from .backend import make_backend  # [warp backend]
from .mujoco_env import HeightMap, build_sim_model
from .randomization import PushState, delayed_action_index, sample_domain
from .reference import Reference
from .rewards import TERMS, RewardState, compute_rewards

# Measured by bench/env.py on the 2-core development machine (see docs/env.md).
AUTO_STEPPING = "rollout"
MAX_DELAY_ACTIONS = 3  # delay ≤ 25 ms = 5 physics steps < 2 control steps: a_t, a_{t−1}, a_{t−2}


class G1TrackingEnv(VecEnv):
    """Tracking of one reference clip by ``num_envs`` simulated robots."""

    def __init__(
        self,
        reference: Reference,
        cfg: EnvConfig | None = None,
        num_envs: int = 16,
        device: str = "cpu",
        seed: int = 0,
        profile=None,
        torque_gate: Callable[["G1TrackingEnv"], np.ndarray] | None = None,
        extra_obs: Callable[["G1TrackingEnv"], np.ndarray] | None = None,
        extra_obs_dim: int = 0,
        backend: str = "cpu",  # [warp backend] "cpu" | "warp"
    ):
        self.cfg = cfg or EnvConfig()
        self.profile = profile or get_profile(self.cfg.robot)
        self.reference = reference
        self.num_envs = int(num_envs)
        self.num_actions = self.profile.num_dof
        self.max_episode_length = int(reference.num_steps)
        self.device = device
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self.torque_gate = torque_gate
        self.extra_obs = extra_obs
        self.extra_obs_dim = int(extra_obs_dim) if extra_obs is not None else 0
        self.rng = np.random.default_rng(seed)
        self.dt = self.cfg.control_dt_s
        c = self.cfg
        p = self.profile
        K, N = p.num_dof, self.num_envs

        self.base_model = build_sim_model(p, reference.scene, c)
        # [warp backend] physics behind one interface: C MuJoCo per environment, or one batched MuJoCo Warp model.
        self.physics = make_backend(backend, self.base_model, p, c, N, device=device)
        self.sims = getattr(self.physics, "sims", [])  # the C back end's per-environment TrackingSim
        m = self.base_model
        self.qpos_adr = np.array([m.joint(n).qposadr[0] for n in p.joint_names])
        self.dof_adr = np.array([m.joint(n).dofadr[0] for n in p.joint_names])
        self._jnt_ids = np.array([m.joint(n).id for n in p.joint_names])  # for the gated effort range
        self.keypoint_ids = np.array([m.body(n).id for n in reference.body_names])
        self.feet_ids = np.array([m.body(b).id for b in p.foot_bodies])
        self.root_id = m.body(p.root_body).id
        self.com_ids = np.array([m.body(b).id for b in c.randomization.com_offset_bodies], dtype=np.int64)
        self.non_feet_mask = np.array([not any(k in n for k in c.rewards.feet_joint_keywords) for n in p.joint_names], dtype=np.float64)
        self.default_dof = p.default_pose_rad.copy()
        self.kp_nominal = p.kp_nm_rad * c.pd_gain_scale
        self.kd_nominal = p.kd_nm_s_rad * np.sqrt(c.pd_gain_scale)
        self.effort = p.effort_limit_nm.copy()
        self.action_scale = c.action_scale * (self.effort / self.kp_nominal if c.action_scale_by_effort else np.ones(K))
        self.scene_friction = reference.scene.friction if reference.scene is not None else 1.0

        # Terrain: cast once over the clip's reach (root path ± 1 m) plus every box.
        xy = reference.root_pos_m[:, :2]
        lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
        if reference.scene is not None and reference.scene.boxes:
            corners = np.concatenate([b.corners_m()[:, :2] for b in reference.scene.boxes])
            lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
        self.heightmap = HeightMap(reference.scene, (lo[0], hi[0], lo[1], hi[1]))
        self.height_offsets = obs_mod.height_sample_offsets(c.height_grid_m)

        # Reference-derived constants.
        self.ref_proj_gravity = obs_mod.projected_gravity(reference.root_quat_wxyz)

        # Buffers.
        self.ref_step = np.zeros(N, dtype=np.int64)
        self.action_hist = np.zeros((N, MAX_DELAY_ACTIONS, K))
        self.prev_action = np.zeros((N, K))
        self.last_dof_vel = np.zeros((N, K))
        self.gate = np.ones((N, K))
        self.applied_targets = np.tile(self.default_dof, (N, c.decimation, 1))
        self.qpos = np.zeros((N, m.nq))
        self.qvel = np.zeros((N, m.nv))
        self.body_pos = np.zeros((N, len(self.keypoint_ids), 3))
        self.feet_quat = np.zeros((N, len(self.feet_ids), 4))
        self.frame_size = obs_mod.actor_frame_size(K)
        self.history = np.zeros((N, c.history_steps, self.frame_size))
        self.pushes = PushState(c.pushes, N, self.rng)
        self.domain = sample_domain(c.randomization, self.rng, N, m.nbody, K, len(self.com_ids), c.sim_dt_s, self.scene_friction)

        # Stepping back end.
        self.stepping = self.physics.stepping  # [warp backend] "rollout" | "threads" | "loop" | "warp"
        self._obs: TensorDict | None = None
        self.reset()

    # ================================================================ public
    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self) -> TensorDict:
        """Reset every environment (new randomisation, new start phase)."""
        self._reset_ids(np.arange(self.num_envs))
        self._obs = self._observe(np.arange(self.num_envs))
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        c = self.cfg
        N = self.num_envs
        a = np.clip(actions.detach().to("cpu").numpy().astype(np.float64), -c.action_clip, c.action_clip)
        self.action_hist[:, 1:] = self.action_hist[:, :-1]
        self.action_hist[:, 0] = a
        idx = delayed_action_index(self.domain.delay_steps, c.decimation)  # (N, dec)
        applied = self.action_hist[np.arange(N)[:, None], idx]  # (N, dec, K)
        targets = self.default_dof + self.action_scale * applied
        self.applied_targets = targets
        if self.torque_gate is not None:
            self.gate = np.clip(np.asarray(self.torque_gate(self), dtype=np.float64).reshape(N, -1), 0.0, 1.0)
            self._write_gains(np.arange(N))
        force = self.pushes.advance(self.dt).copy()
        self.physics.step(targets, force)  # [warp backend]
        self._read_state(np.arange(N))
        self.ref_step += 1
        self.episode_length_buf += 1

        dof_pos, dof_vel = self.qpos[:, self.qpos_adr], self.qvel[:, self.dof_adr]
        dof_acc = (dof_vel - self.last_dof_vel) / self.dt
        torque = self.pd_torque(targets[:, -1], dof_pos, dof_vel)
        terminated = self._terminated()
        time_out = term.clip_end(self.ref_step, self.reference.num_steps) & ~terminated
        r = self.reference
        k = np.minimum(self.ref_step, r.num_steps - 1)
        state = RewardState(
            body_pos_m=self.body_pos, ref_body_pos_m=r.body_pos_m[k],
            root_quat_wxyz=self.qpos[:, 3:7], ref_root_quat_wxyz=r.root_quat_wxyz[k],
            root_lin_vel_m_s=self.qvel[:, 0:3], ref_root_lin_vel_m_s=r.root_lin_vel_m_s[k],
            dof_pos_rad=dof_pos, ref_dof_pos_rad=r.dof_pos_rad[k],
            dof_vel_rad_s=dof_vel, ref_dof_vel_rad_s=r.dof_vel_rad_s[k],
            dof_acc_rad_s2=dof_acc, action=a, prev_action=self.prev_action, torque_nm=torque,
            feet_quat_wxyz=self.feet_quat, terminated=terminated,
        )
        reward, terms = compute_rewards(state, c.rewards, self.non_feet_mask, self.dt)
        reward = np.nan_to_num(reward, nan=c.rewards.weights.termination, posinf=0.0, neginf=c.rewards.weights.termination)
        self.prev_action = a
        self.last_dof_vel = dof_vel
        self.last_torque = torque
        dones = terminated | time_out

        log = {f"Reward/{name}": float(np.nan_to_num(terms[name]).mean()) for name in TERMS}
        log["Episode/terminated_frac"] = float(terminated.mean())
        log["Episode/mean_phase"] = float(k.mean() / max(r.num_steps - 1, 1))
        extras = {"time_outs": torch.as_tensor(time_out, device=self.device), "log": log}

        done_ids = np.nonzero(dones)[0]
        if len(done_ids):
            self._reset_ids(done_ids)
        self._obs = self._observe(done_ids)
        return (
            self._obs,
            torch.as_tensor(reward, dtype=torch.float32, device=self.device),
            torch.as_tensor(dones, dtype=torch.long, device=self.device),
            extras,
        )

    def pd_torque(self, target: np.ndarray, dof_pos: np.ndarray, dof_vel: np.ndarray) -> np.ndarray:
        """τ = w ⊙ clip(s ⊙ (Kp·(q* − q) − Kd·q̇), ±effort): what the servo applies (N m).

        The gate comes after the effort clip (issue 11: τ_t = clip(τ_PD(a_t)) ⊙ w_t)."""
        d = self.domain
        kp = self.kp_nominal * d.kp_scale
        kd = self.kd_nominal * d.kd_scale
        tau = d.motor_strength * (kp * (target - dof_pos) - kd * dof_vel)
        return self.gate * np.clip(tau, -self.effort, self.effort)

    def close(self) -> None:
        self.physics.close()  # [warp backend]

    # =============================================================== internals
    def _write_gains(self, ids: np.ndarray) -> None:
        d = self.domain
        g = self.gate * d.motor_strength
        kp = g * self.kp_nominal * d.kp_scale
        kd = g * self.kd_nominal * d.kd_scale
        # Gate after the effort clip: clip(w·s·τ, ±w·e) = w·clip(s·τ, ±e) for w ≥ 0, so the joint's
        # actuator force range is scaled by w too (w = 0: range [0, 0], no torque at all).
        frc = self.gate * self.effort
        self.physics.set_gains(ids, kp[ids], kd[ids], frc[ids])  # [warp backend]

    def _reset_ids(self, ids: np.ndarray) -> None:
        c, r = self.cfg, self.reference
        n = len(ids)
        new = sample_domain(c.randomization, self.rng, n, self.base_model.nbody, self.num_actions, len(self.com_ids), c.sim_dt_s, self.scene_friction)
        for f in ("mass_scale", "com_offset_m", "friction", "motor_strength", "kp_scale", "kd_scale", "delay_steps", "delay_ms"):
            getattr(self.domain, f)[ids] = getattr(new, f)
        self.gate[ids] = 1.0
        if c.reference_state_init and r.num_steps > 2:
            phase = self.rng.integers(0, r.num_steps - 1, size=n)
        else:
            phase = np.zeros(n, dtype=np.int64)
        self.ref_step[ids] = phase
        qpos = self.profile.qpos_from(r.root_pos_m[phase], r.root_quat_wxyz[phase], r.dof_pos_rad[phase])
        qpos = np.atleast_2d(qpos)
        # Build full-model qpos (the scene adds no joints, so the layouts agree).
        qvel = np.zeros((n, self.base_model.nv))
        qvel[:, 0:3] = r.root_lin_vel_m_s[phase]
        qvel[:, 3:6] = rot.quat_rotate(rot.quat_conj(r.root_quat_wxyz[phase]), r.root_ang_vel_rad_s[phase])  # free joint: local frame
        qvel[:, self.dof_adr] = r.dof_vel_rad_s[phase]
        if c.init_noise_joint_rad > 0:
            qpos[:, self.qpos_adr] += self.rng.uniform(-c.init_noise_joint_rad, c.init_noise_joint_rad, size=(n, self.num_actions))
        d = self.domain  # [warp backend]
        self.physics.set_domain(ids, d.mass_scale[ids], d.com_offset_m[ids], self.com_ids, d.friction[ids])
        self.physics.set_state(ids, qpos, qvel)
        self._write_gains(ids)
        self.pushes.reset(ids)
        self.action_hist[ids] = 0.0
        self.prev_action[ids] = 0.0
        self.last_dof_vel[ids] = r.dof_vel_rad_s[phase]
        self.episode_length_buf[torch.as_tensor(ids, dtype=torch.long)] = 0
        self._read_state(ids)

    def _read_state(self, ids: np.ndarray) -> None:
        qpos, qvel, xpos, xquat = self.physics.read(ids)  # [warp backend]
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.body_pos[ids] = xpos[:, self.keypoint_ids]
        self.feet_quat[ids] = xquat[:, self.feet_ids]

    def _terminated(self) -> np.ndarray:
        tc, r = self.cfg.terminations, self.reference
        k = np.minimum(self.ref_step, r.num_steps - 1)
        g = obs_mod.projected_gravity(self.qpos[:, 3:7])
        out = term.root_height_error(self.qpos[:, 2], r.root_pos_m[k, 2], tc.root_height_error_m)
        out |= term.tilt_error(g, self.ref_proj_gravity[k], tc.tilt_error_rad)
        if tc.min_episode_steps:
            out &= self.episode_length_buf.cpu().numpy() >= tc.min_episode_steps
        out |= term.non_finite(self.qpos, self.qvel)
        return out

    def _actor_frame(self) -> np.ndarray:
        r = self.reference
        k = np.minimum(self.ref_step, r.num_steps - 1)
        root_pos, root_quat = self.qpos[:, 0:3], self.qpos[:, 3:7]
        pts = obs_mod.height_sample_points(root_pos, root_quat, self.height_offsets)
        heights = obs_mod.terrain_heights(root_pos, self.heightmap(pts), self.cfg.height_ray_max_m)
        return obs_mod.actor_frame(
            self.qpos[:, self.qpos_adr], self.qvel[:, self.dof_adr], self.qvel[:, 3:6],
            obs_mod.projected_gravity(root_quat), self.prev_action, r.dof_pos_rad[k], r.dof_vel_rad_s[k], heights,
        )

    def _observe(self, reset_ids: np.ndarray) -> TensorDict:
        frame = np.nan_to_num(self._actor_frame(), nan=0.0, posinf=0.0, neginf=0.0)
        if len(reset_ids):
            self.history[reset_ids] = frame[reset_ids, None, :]
        actor = obs_mod.stack_history(frame, self.history)
        if self.cfg.history_steps:
            self.history[:, :-1] = self.history[:, 1:]
            self.history[:, -1] = frame
        v_body = rot.quat_rotate(rot.quat_conj(self.qpos[:, 3:7]), self.qvel[:, 0:3])
        priv = obs_mod.privileged(np.nan_to_num(v_body), self.domain.friction, self.pushes.force_n)
        groups = {
            "actor": torch.as_tensor(actor, dtype=torch.float32, device=self.device),
            "privileged": torch.as_tensor(priv, dtype=torch.float32, device=self.device),
        }
        if self.extra_obs is not None:
            extra = np.asarray(self.extra_obs(self), dtype=np.float32).reshape(self.num_envs, self.extra_obs_dim)
            groups["wm"] = torch.as_tensor(extra, device=self.device)
        return TensorDict(groups, batch_size=[self.num_envs], device=self.device)

    # [warp backend] the C stepping (rollout / threads / loop) moved to backend.CpuBackend.
