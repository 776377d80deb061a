"""The weightlessness mechanism (WM) inside the control loop: its input from the robot, its output as torque gate.

Paper, "Weightless-Action Policy Fine-tune": each control step the trained WM network predicts a relax
level per joint, w_t = W_θ[q_h, q_t, q^r_f], from the robot's OWN current and past joint positions and the
reference's future frames from the current phase; the joint torques become τ_t = τ(a_t) · w_t (applied
after the effort clip by the environment, see ``wmtrain/env/vec_env.py``). The WM output also joins the
actor's observation (group ``"wm"``)::

    gate = WMGate.from_checkpoint("wm/best.pt", num_envs=64)          # or wm_hooks(path, num_envs)
    env = G1TrackingEnv(ref, cfg, num_envs=64, **gate.hooks())
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError

from .wm.checkpoint import load_bundle
from .wm.inference import WMInference


def future_reference_frames(ref_dof_pos_rad: np.ndarray, phase: np.ndarray, future_frames: int) -> np.ndarray:
    """q^r_f: the reference's joint positions at frames k, k+1, ..., k+l−1 from each env's phase k (rad).

    The same layout as the WM's training windows with δ = 0 (``wmtrain.windows``); past the clip's end
    the last frame repeats (the windows' edge rule). ``ref_dof_pos_rad`` (T, K), ``phase`` (N,) → (N, l, K)."""
    T = len(ref_dof_pos_rad)
    idx = np.clip(np.asarray(phase, dtype=np.int64)[:, None] + np.arange(future_frames)[None, :], 0, T - 1)
    return ref_dof_pos_rad[idx]


class WMGate:
    """The WM network run batched over an environment's robots; its output gates torques and is observed.

    Each control step ``update(env)`` (called from the observation hook, i.e. once per env step, after
    physics and after episode resets) feeds the WM the robot's own current joint positions
    ``env.qpos[:, env.qpos_adr]`` and the reference's future frames from each env's current phase; the
    WM's own history buffer therefore holds the robot's past joint positions, never the reference's.
    Environments that were just reset (episode length 0) get a fresh WM state first. The w computed from
    the state after step t gates the torques of step t+1 and is what the actor sees when choosing a_{t+1}.
    """

    def __init__(self, wm, joint_index: np.ndarray | None = None, source: str | None = None):
        self.wm = wm  # WMInference
        self.joint_index = joint_index  # env joint order → WM joint order (None: identical)
        self.source = source
        self.num_joints = wm.num_joints
        self.w: np.ndarray | None = None  # (N, K) env joint order, last output
        self.last_q_now: np.ndarray | None = None  # (N, K) WM order: the last input, for inspection/tests
        self.last_q_future: np.ndarray | None = None  # (N, l, K)

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        num_envs: int,
        device: str = "cpu",
        joint_names: list[str] | None = None,
        control_dt_s: float | None = None,
    ) -> WMGate:
        bundle = load_bundle(path, device)
        if control_dt_s is not None and abs(bundle.timestep_hz * control_dt_s - 1.0) > 1e-6:
            raise InputError(
                f"WM was trained at {bundle.timestep_hz:g} Hz but the environment steps at {1.0 / control_dt_s:g} Hz",
                path,
            )
        index = None
        if joint_names is not None and list(joint_names) != list(bundle.joint_names):
            missing = sorted(set(bundle.joint_names) - set(joint_names))
            if missing or len(joint_names) != len(bundle.joint_names):
                raise InputError(f"WM joints do not match the robot's (missing {missing[:4]})", path)
            index = np.array([list(joint_names).index(n) for n in bundle.joint_names])
        return cls(WMInference.from_bundle(bundle, num_envs=num_envs, device=device), index, str(path))

    # -------------------------------------------------------------- input
    def wm_input(self, env) -> tuple[np.ndarray, np.ndarray]:
        """(q_t, q^r_f) for every env in the WM's joint order: the robot's joints now, the reference's next l frames."""
        q_now = env.qpos[:, env.qpos_adr]
        phase = np.minimum(env.ref_step, env.reference.num_steps - 1)
        q_future = future_reference_frames(env.reference.dof_pos_rad, phase, self.wm.future_frames)
        if self.joint_index is not None:
            q_now, q_future = q_now[:, self.joint_index], q_future[:, :, self.joint_index]
        return q_now, q_future

    def update(self, env) -> np.ndarray:
        """One WM step for every env (resetting the WM state of envs whose episode just started) → w (N, K) ∈ [0, 1]."""
        fresh = np.nonzero(env.episode_length_buf.cpu().numpy() == 0)[0]
        if len(fresh):
            self.wm.reset(fresh if len(fresh) < env.num_envs else None)
        q_now, q_future = self.wm_input(env)
        self.last_q_now, self.last_q_future = q_now, q_future
        w = np.asarray(self.wm.step(q_now.astype(np.float32), q_future.astype(np.float32)), dtype=np.float64)
        if self.joint_index is not None:
            out = np.empty_like(w)
            out[:, self.joint_index] = w
            w = out
        self.w = np.clip(w, 0.0, 1.0)
        return self.w

    # --------------------------------------------------------------- hooks
    def torque_gate(self, env) -> np.ndarray:
        """The env's ``torque_gate`` hook: the w of the current state (computed by the last observation)."""
        if self.w is None:
            self.update(env)
        return self.w

    def extra_obs(self, env) -> np.ndarray:
        """The env's ``extra_obs`` hook (observation group ``"wm"``): advances the WM one step."""
        return self.update(env).astype(np.float32)

    def hooks(self) -> dict:
        """Keyword arguments for ``G1TrackingEnv``: torque gate, extra observation and its size."""
        return {"torque_gate": self.torque_gate, "extra_obs": self.extra_obs, "extra_obs_dim": self.num_joints}


def wm_hooks(
    wm_checkpoint: str | Path, num_envs: int, device: str = "cpu", profile=None, control_dt_s: float | None = None
) -> dict:
    """``G1TrackingEnv`` keyword arguments that put the WM of ``wm_checkpoint`` into the loop (own state per env
    set)."""
    names = list(profile.joint_names) if profile is not None else None
    gate = WMGate.from_checkpoint(wm_checkpoint, num_envs, device=device, joint_names=names, control_dt_s=control_dt_s)
    return gate.hooks()
