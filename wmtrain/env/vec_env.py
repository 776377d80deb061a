"""N tracking environments behind rsl_rl's ``VecEnv`` (rsl-rl-lib 5.x: TensorDict observation groups).

The task lives here — observations, rewards, terminations, randomisation draws, action delay, pushes,
start sampling, curricula, the stage-2 torque gate — and physics behind ``backend.PhysicsBackend``:
``backend="cpu"`` (default) steps one C MuJoCo model copy per environment (``backend.CpuBackend``),
``backend="warp"`` every environment in one batched MuJoCo Warp model on ``device``
(``warp_backend.WarpBackend``, docs/scale.md). The back end is a constructor argument, not part of
``EnvConfig``: it changes how, not what, is simulated.

Clips: ``reference`` is one :class:`Reference` or several (a :class:`MotionLibrary`); each environment
draws its clip at every reset and runs a global frame index ``ref_step`` on the library's timeline.

Stage-2 hooks: ``torque_gate(env) -> (N, K)`` multiplies the PD torques, τ = clip(τ_PD(a)) ⊙ w, each
control step (a gain factor on the servo with the effort range scaled by w too, so the gate acts after
the effort clip); ``extra_obs(env) -> (N, extra_obs_dim)`` adds the observation group ``"wm"``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.robots import get_profile

from . import curriculum as cur
from . import gains as gains_mod
from . import observations as obs_mod
from . import terminations as term
from .backend import make_backend
from .config import EnvConfig
from .motion_library import MotionLibrary, as_library, check_same_scene_layout, scene_geom_params
from .mujoco_env import HeightMap, build_sim_model
from .randomization import PushState, delayed_action_index, sample_domain
from .rewards import TERMS, RewardState, compute_rewards
from .start_sampler import StartSampler

MAX_DELAY_TARGETS = 3  # delay ≤ 25 ms = 5 physics steps < 2 control steps: q*_t, q*_{t−1}, q*_{t−2}


class G1TrackingEnv(VecEnv):
    """Tracking of one reference clip, or of a library of clips, by ``num_envs`` simulated robots."""

    def __init__(
        self,
        reference,
        cfg: EnvConfig | None = None,
        num_envs: int = 16,
        device: str = "cpu",
        seed: int = 0,
        profile=None,
        torque_gate: Callable[[G1TrackingEnv], np.ndarray] | None = None,
        extra_obs: Callable[[G1TrackingEnv], np.ndarray] | None = None,
        extra_obs_dim: int = 0,
        backend: str = "cpu",
    ):
        self.cfg = cfg or EnvConfig()
        self.profile = profile or get_profile(self.cfg.robot)
        self.library: MotionLibrary = as_library(reference)
        self.reference = self.library.reference
        self.num_envs = int(num_envs)
        self.num_actions = self.profile.num_dof
        self.max_episode_length = int(self.library.lengths.max())
        self.device = device
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self.torque_gate = torque_gate
        self.extra_obs = extra_obs
        self.extra_obs_dim = int(extra_obs_dim) if extra_obs is not None else 0
        self.rng = np.random.default_rng(seed)
        self.dt = self.cfg.control_dt_s
        c, p, lib = self.cfg, self.profile, self.library
        N = self.num_envs
        if c.assist.enabled and c.pushes.body != p.root_body:
            raise InputError(
                f"env config: the assistive wrench acts on the root '{p.root_body}', so pushes.body must be it too"
            )

        models = [build_sim_model(p, r.scene, c) for r in lib.clips]
        self.base_model = models[0]
        self.scene_params = [scene_geom_params(mm) for mm in models]
        check_same_scene_layout(self.scene_params, lib.clip_ids)
        self.physics = make_backend(backend, self.base_model, p, c, N, device=device)
        if backend != "cpu" and lib.num_clips > 1:
            raise InputError("a motion library of several clips needs the cpu back end (per-environment scenes)")
        self.sims = getattr(self.physics, "sims", [])  # the C back end's per-environment TrackingSim
        m = self.base_model
        self.qpos_adr = np.array([m.joint(n).qposadr[0] for n in p.joint_names])
        self.dof_adr = np.array([m.joint(n).dofadr[0] for n in p.joint_names])
        self.keypoint_ids = np.array([m.body(n).id for n in self.reference.body_names])
        self.feet_ids = np.array([m.body(b).id for b in p.foot_bodies])
        self.root_id = m.body(p.root_body).id
        self.com_ids = np.array([m.body(b).id for b in c.randomization.com_offset_bodies], dtype=np.int64)
        self.non_feet_mask = np.array(
            [not any(k in n for k in c.rewards.feet_joint_keywords) for n in p.joint_names], dtype=np.float64
        )
        self.default_dof = p.default_pose_rad.copy()
        self.ankle_pitch_ids = np.array([i for i, n in enumerate(p.joint_names) if "ankle_pitch" in n], dtype=np.int64)
        self.kp_nominal, self.kd_nominal = gains_mod.gain_set(c.gains, p, c.pd_gain_scale)
        self.effort = p.effort_limit_nm.copy()
        self.action_scale = gains_mod.action_scale(
            c.gains, c.action_scale, self.effort, self.kp_nominal, c.action_scale_by_effort
        )
        self.scene_friction = lib.clips[0].scene.friction if lib.clips[0].scene is not None else 1.0
        self.heightmaps = [_heightmap(r) for r in lib.clips]
        self.heightmap = self.heightmaps[0]  # the first clip's terrain (the only one for a single clip)
        self.height_offsets = obs_mod.height_sample_offsets(c.height_grid_m)
        self.ref_proj_gravity = obs_mod.projected_gravity(self.reference.root_quat_wxyz)
        self.foot_body = np.zeros(m.nbody, dtype=bool)
        self.foot_body[self.feet_ids] = True
        self.start_sampler = StartSampler(c.start, lib.lengths, self.dt)
        by_success = c.assist.enabled and c.assist.fade == "performance"
        self.assist_fade = cur.PerformanceFade(c.assist) if by_success else None

        self._init_buffers()
        self.stepping = self.physics.stepping
        self._obs: TensorDict | None = None
        self.reset()

    # ================================================================ public
    @property
    def progress(self) -> float:
        """Training progress p ∈ [0, 1] of the curricula (1 without a curriculum)."""
        return cur.progress(self.cfg.curriculum, self.common_step)

    @property
    def assist_scale(self) -> float:
        """Scale s of the assistive wrench now: the time fade's s(p), or the performance fade's state."""
        if self.assist_fade is not None:
            return self.assist_fade.scale
        return cur.assist_scale(self.cfg.assist, self.progress)

    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self) -> TensorDict:
        """Reset every environment (new clip, randomisation and start phase)."""
        self._reset_ids(np.arange(self.num_envs))
        self._obs = self._observe(np.arange(self.num_envs))
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        c, r = self.cfg, self.reference
        N = self.num_envs
        a = np.clip(actions.detach().to("cpu").numpy().astype(np.float64), -c.action_clip, c.action_clip)
        # The whole target issued now (reference feed-forward, ankle law, action) goes through the randomised delay.
        self.target_hist[:, 1:] = self.target_hist[:, :-1]
        self.target_hist[:, 0] = self.issued_targets(a)
        idx = delayed_action_index(self.domain.delay_steps, c.decimation)  # (N, dec)
        targets = self.target_hist[np.arange(N)[:, None], idx]  # (N, dec, K)
        self.applied_targets = targets
        if self.torque_gate is not None:
            self.gate = np.clip(np.asarray(self.torque_gate(self), dtype=np.float64).reshape(N, -1), 0.0, 1.0)
            self._write_gains(np.arange(N))
        self.pushes.cfg = cur.scaled_pushes(c.pushes, c.curriculum, self.progress)
        wrench = np.zeros((N, 6))
        wrench[:, :3] = self.pushes.advance(self.dt)
        self.assist = self._assist_wrench()
        self.physics.step(targets, wrench + self.assist)
        self._read_state(np.arange(N))
        self.ref_step += 1
        self.episode_length_buf += 1
        self.common_step += 1

        dof_pos, dof_vel = self.qpos[:, self.qpos_adr], self.qvel[:, self.dof_adr]
        dof_acc = (dof_vel - self.last_dof_vel) / self.dt
        torque = self.pd_torque(targets[:, -1], dof_pos, dof_vel)
        terminated = self._terminated()
        time_out = (self.ref_step >= self.ref_last) & ~terminated
        k = np.minimum(self.ref_step, self.ref_last)
        state = RewardState(
            body_pos_m=self.body_pos,
            ref_body_pos_m=r.body_pos_m[k],
            root_quat_wxyz=self.qpos[:, 3:7],
            ref_root_quat_wxyz=r.root_quat_wxyz[k],
            root_lin_vel_m_s=self.qvel[:, 0:3],
            ref_root_lin_vel_m_s=r.root_lin_vel_m_s[k],
            dof_pos_rad=dof_pos,
            ref_dof_pos_rad=r.dof_pos_rad[k],
            dof_vel_rad_s=dof_vel,
            ref_dof_vel_rad_s=r.dof_vel_rad_s[k],
            dof_acc_rad_s2=dof_acc,
            action=a,
            prev_action=self.prev_action,
            torque_nm=torque,
            feet_quat_wxyz=self.feet_quat,
            terminated=terminated,
        )
        reward, terms = compute_rewards(state, c.rewards, self.non_feet_mask, self.dt)
        reward = np.nan_to_num(
            reward, nan=c.rewards.weights.termination, posinf=0.0, neginf=c.rewards.weights.termination
        )
        self.prev_action = a
        self.last_dof_vel = dof_vel
        self.last_torque = torque
        dones = terminated | time_out

        local = k - self.library.first_frame(self.clip)
        log = {f"Reward/{name}": float(np.nan_to_num(terms[name]).mean()) for name in TERMS}
        log["Episode/terminated_frac"] = float(terminated.mean())
        log["Episode/mean_phase"] = float(np.mean(local / np.maximum(self.library.lengths[self.clip] - 1, 1)))
        log["Curriculum/progress"] = self.progress
        log["Curriculum/assist_scale"] = self.assist_scale
        extras = {"time_outs": torch.as_tensor(time_out, device=self.device), "log": log}

        done_ids = np.nonzero(dones)[0]
        self.start_sampler.record_failures(self.clip[done_ids], local[done_ids], terminated[done_ids])
        if self.assist_fade is not None and len(done_ids):
            self.assist_fade.record(self.episode_length_buf.cpu().numpy()[done_ids], time_out[done_ids])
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
        """τ = w ⊙ clip(s ⊙ (Kp·(q* − q) − Kd·q̇), ±effort): what the servo applies (N m), the gate after the clip."""
        d = self.domain
        kp = self.kp_nominal * d.kp_scale
        kd = self.kd_nominal * d.kd_scale
        tau = d.motor_strength * (kp * (target - dof_pos) - kd * dof_vel)
        return self.gate * np.clip(tau, -self.effort, self.effort)

    def close(self) -> None:
        self.physics.close()

    # =============================================================== internals
    def _init_buffers(self) -> None:
        """Per-environment state: clip and phase, action history, last readings, observation history, draws."""
        c, m, K, N = self.cfg, self.base_model, self.profile.num_dof, self.num_envs
        self.clip = np.zeros(N, dtype=np.int64)
        self.ref_step = np.zeros(N, dtype=np.int64)
        self.ref_last = np.zeros(N, dtype=np.int64)
        self.target_hist = np.tile(self.default_dof, (N, MAX_DELAY_TARGETS, 1))  # issued q*, newest first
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
        self.domain = sample_domain(
            c.randomization, self.rng, N, m.nbody, K, len(self.com_ids), c.sim_dt_s, self.scene_friction
        )
        self.common_step = 0  # control steps taken by every environment: the curricula's clock
        self.assist = np.zeros((N, 6))

    def issued_targets(self, actions: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
        """(n, K) targets q* issued now for ``actions`` (n, K) of environments ``ids`` (default all): default pose,
        or (residual) the reference's pose at the current phase, + s·a + the ankle law on the current state."""
        ids = slice(None) if ids is None else ids
        k = np.minimum(self.ref_step[ids], self.ref_last[ids])
        base = self.reference.dof_pos_rad[k] if self.cfg.residual_actions else self.default_dof
        targets = base + self.action_scale * actions
        if self.cfg.ankle_tilt_feedback:
            targets[:, self.ankle_pitch_ids] += (self.cfg.ankle_tilt_feedback * self.forward_tilt_error()[ids])[:, None]
        return targets

    def forward_tilt_error(self) -> np.ndarray:
        """(N,) g_x − ĝ_x: the forward component of the gravity direction in the pelvis frame, robot minus the
        reference at the current phase (≈ the forward tilt error in rad)."""
        k = np.minimum(self.ref_step, self.ref_last)
        return obs_mod.projected_gravity(self.qpos[:, 3:7])[:, 0] - self.ref_proj_gravity[k, 0]

    def _assist_wrench(self) -> np.ndarray:
        s = self.assist_scale
        k = np.minimum(self.ref_step + 1, self.ref_last)  # where the reference is at the end of this step
        r = self.reference
        w_world = rot.quat_rotate(self.qpos[:, 3:7], self.qvel[:, 3:6])
        return cur.assist_wrench(
            self.cfg.assist,
            s,
            self.qpos[:, 0:3],
            r.root_pos_m[k],
            self.qvel[:, 0:3],
            self.qpos[:, 3:7],
            r.root_quat_wxyz[k],
            w_world,
        )

    def _write_gains(self, ids: np.ndarray) -> None:
        d = self.domain
        g = self.gate * d.motor_strength
        kp = g * self.kp_nominal * d.kp_scale
        kd = g * self.kd_nominal * d.kd_scale
        # Gate after the effort clip: clip(w·s·τ, ±w·e) = w·clip(s·τ, ±e) for w ≥ 0, so the joint's
        # actuator force range is scaled by w too (w = 0: range [0, 0], no torque at all).
        frc = self.gate * self.effort
        self.physics.set_gains(ids, kp[ids], kd[ids], frc[ids])

    def _reset_ids(self, ids: np.ndarray) -> None:
        c, r, lib = self.cfg, self.reference, self.library
        n = len(ids)
        rand = cur.scaled_randomization(c.randomization, c.curriculum, self.progress)
        new = sample_domain(
            rand,
            self.rng,
            n,
            self.base_model.nbody,
            self.num_actions,
            len(self.com_ids),
            c.sim_dt_s,
            self.scene_friction,
        )
        for f in (
            "mass_scale",
            "com_offset_m",
            "friction",
            "motor_strength",
            "kp_scale",
            "kd_scale",
            "delay_steps",
            "delay_ms",
        ):
            getattr(self.domain, f)[ids] = getattr(new, f)
        self.gate[ids] = 1.0
        clips = lib.sample_clips(self.rng, n) if lib.num_clips > 1 else np.zeros(n, dtype=np.int64)
        if c.reference_state_init:
            local = self.start_sampler.sample(self.rng, clips)
        else:
            local = np.zeros(n, dtype=np.int64)
        phase = lib.first_frame(clips) + local
        self.clip[ids] = clips
        self.ref_step[ids] = phase
        self.ref_last[ids] = lib.last_frame(clips)
        if lib.num_clips > 1:
            self._set_scenes(ids, clips)
        qpos = np.atleast_2d(self.profile.qpos_from(r.root_pos_m[phase], r.root_quat_wxyz[phase], r.dof_pos_rad[phase]))
        qvel = np.zeros((n, self.base_model.nv))  # the scene adds no joints, so the layouts agree
        qvel[:, 0:3] = r.root_lin_vel_m_s[phase]
        qvel[:, 3:6] = rot.quat_rotate(
            rot.quat_conj(r.root_quat_wxyz[phase]), r.root_ang_vel_rad_s[phase]
        )  # free joint: local frame
        qvel[:, self.dof_adr] = r.dof_vel_rad_s[phase]
        if c.init_noise_joint_rad > 0:
            qpos[:, self.qpos_adr] += self.rng.uniform(
                -c.init_noise_joint_rad, c.init_noise_joint_rad, size=(n, self.num_actions)
            )
        d = self.domain
        self.physics.set_domain(ids, d.mass_scale[ids], d.com_offset_m[ids], self.com_ids, d.friction[ids])
        self.physics.set_state(ids, qpos, qvel)
        self._write_gains(ids)
        self.pushes.reset(ids)
        self.prev_action[ids] = 0.0
        self.last_dof_vel[ids] = r.dof_vel_rad_s[phase]
        self.episode_length_buf[torch.as_tensor(ids, dtype=torch.long)] = 0
        self._read_state(ids)
        # Before the first action the controller holds the zero action's target at the start state.
        self.target_hist[ids] = self.issued_targets(np.zeros((n, self.num_actions)), ids)[:, None, :]

    def _set_scenes(self, ids: np.ndarray, clips: np.ndarray) -> None:
        """Each environment's scene geoms become those of its clip's scene (same layout, other sizes/poses)."""
        for i, cl in zip(ids, clips, strict=True):
            sp, mm = self.scene_params[cl], self.sims[i].model
            g = sp["ids"]
            for f in ("size", "pos", "quat", "rbound", "aabb"):
                getattr(mm, f"geom_{f}")[g] = sp[f]

    def _read_state(self, ids: np.ndarray) -> None:
        qpos, qvel, xpos, xquat = self.physics.read(ids)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.body_pos[ids] = xpos[:, self.keypoint_ids]
        self.feet_quat[ids] = xquat[:, self.feet_ids]

    def _terminated(self) -> np.ndarray:
        tc, r = self.cfg.terminations, self.reference
        if tc.mode == "robot":
            out = self.qpos[:, 2] < tc.fall_pelvis_height_m
            out |= self.physics.ground_contact(self.foot_body)
        else:
            h_err, tilt = cur.termination_thresholds(tc, self.progress)
            k = np.minimum(self.ref_step, self.ref_last)
            g = obs_mod.projected_gravity(self.qpos[:, 3:7])
            out = term.root_height_error(self.qpos[:, 2], r.root_pos_m[k, 2], h_err)
            out |= term.tilt_error(g, self.ref_proj_gravity[k], tilt)
        if tc.min_episode_steps:
            out &= self.episode_length_buf.cpu().numpy() >= tc.min_episode_steps
        out |= term.non_finite(self.qpos, self.qvel)
        return out

    def _terrain_heights(self, root_pos: np.ndarray, pts: np.ndarray) -> np.ndarray:
        if len(self.heightmaps) == 1:
            return self.heightmaps[0](pts)
        out = np.empty(pts.shape[:-1])
        for cl in np.unique(self.clip):
            sel = self.clip == cl
            out[sel] = self.heightmaps[cl](pts[sel])
        return out

    def _actor_frame(self) -> np.ndarray:
        r = self.reference
        k = np.minimum(self.ref_step, self.ref_last)
        root_pos, root_quat = self.qpos[:, 0:3], self.qpos[:, 3:7]
        pts = obs_mod.height_sample_points(root_pos, root_quat, self.height_offsets)
        heights = obs_mod.terrain_heights(root_pos, self._terrain_heights(root_pos, pts), self.cfg.height_ray_max_m)
        return obs_mod.actor_frame(
            self.qpos[:, self.qpos_adr],
            self.qvel[:, self.dof_adr],
            self.qvel[:, 3:6],
            obs_mod.projected_gravity(root_quat),
            self.prev_action,
            r.dof_pos_rad[k],
            r.dof_vel_rad_s[k],
            heights,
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
        if self.cfg.privileged_domain:
            dom = obs_mod.domain_privileged(self.domain, self.base_model.body_mass, self.cfg.sim_dt_s)
            priv = np.concatenate([priv, dom], axis=1)
        groups = {
            "actor": torch.as_tensor(actor, dtype=torch.float32, device=self.device),
            "privileged": torch.as_tensor(priv, dtype=torch.float32, device=self.device),
        }
        if self.extra_obs is not None:
            extra = np.asarray(self.extra_obs(self), dtype=np.float32).reshape(self.num_envs, self.extra_obs_dim)
            groups["wm"] = torch.as_tensor(extra, device=self.device)
        return TensorDict(groups, batch_size=[self.num_envs], device=self.device)


def _heightmap(ref) -> HeightMap:
    """Terrain of one clip's scene, cast once over the clip's reach (root path ± 1 m) plus every box."""
    xy = ref.root_pos_m[:, :2]
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    if ref.scene is not None and ref.scene.boxes:
        corners = np.concatenate([b.corners_m()[:, :2] for b in ref.scene.boxes])
        lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
    return HeightMap(ref.scene, (lo[0], hi[0], lo[1], hi[1]))
