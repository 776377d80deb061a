"""Stateful, step-by-step WM inference for deployment (the simulator's control loop, 50 Hz).

Each control step the caller gives the robot's own current joint positions q_t and the reference's
next ``future_frames`` frames (from the current phase, δ = 0 — paper: w_t = W_θ[q_h, q_t, q^r_f]);
:class:`WMInference` keeps the last ``history_frames`` own positions and the LSTM state, and returns
w_t. At the first step after a reset the history is filled with q_t (the edge repetition the
training windows use), so stepping through a clip reproduces the training forward pass exactly.
Batched over environments: every array has a leading batch axis B (or none, for a single robot).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from wmtrain.wm.checkpoint import WMBundle, load_bundle
from wmtrain.wm.model import WMNet


class WMInference:
    """w_t = W_θ(x_t) one control step at a time, state carried between steps.

    >>> wm = WMInference.from_checkpoint("run/best.pt", num_envs=1)
    >>> w = wm.step(q_now, q_ref_future)      # (K,), (l, K) rad → (K,) in [0, 1]
    """

    def __init__(
        self,
        model: WMNet,
        history_frames: int,
        future_frames: int,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        joint_names: list[str] | None = None,
    ):
        self.model = model.eval().to(device)
        self.device = torch.device(device)
        self.history_frames = int(history_frames)
        self.future_frames = int(future_frames)
        self.num_joints = model.num_joints
        self.joint_names = list(joint_names) if joint_names is not None else None
        self.num_envs = int(num_envs)
        self.reset()

    @classmethod
    def from_bundle(cls, bundle: WMBundle, num_envs: int = 1, device: str = "cpu") -> WMInference:
        return cls(
            bundle.model,
            bundle.config.history_frames,
            bundle.config.future_frames,
            num_envs,
            device,
            bundle.joint_names,
        )

    @classmethod
    def from_checkpoint(cls, path: str | Path, num_envs: int = 1, device: str = "cpu") -> WMInference:
        return cls.from_bundle(load_bundle(path, device), num_envs, device)

    def reset(self, env_ids=None) -> None:
        """Start over (all environments, or those in ``env_ids``): zero LSTM state, empty history."""
        B, K, H = self.num_envs, self.num_joints, self.history_frames
        if env_ids is None:
            self._h, self._c = self.model.initial_state(B, self.device)
            self._hist = torch.zeros(B, H, K, device=self.device)
            self._fresh = torch.ones(B, dtype=torch.bool, device=self.device)
            return
        idx = torch.as_tensor(env_ids, dtype=torch.long, device=self.device)
        self._h[:, idx] = 0.0
        self._c[:, idx] = 0.0
        self._fresh[idx] = True

    @torch.no_grad()
    def step(self, q_now, q_future) -> np.ndarray | torch.Tensor:
        """One control step. ``q_now`` (B, K) or (K,), ``q_future`` (B, l, K) or (l, K), rad, profile
        joint order → w_t with the same batch layout (numpy in → numpy out, torch in → torch out)."""
        as_numpy = not isinstance(q_now, torch.Tensor)
        q = torch.as_tensor(np.asarray(q_now) if as_numpy else q_now, dtype=torch.float32, device=self.device)
        f = torch.as_tensor(np.asarray(q_future) if as_numpy else q_future, dtype=torch.float32, device=self.device)
        single = q.dim() == 1
        if single:
            q, f = q.unsqueeze(0), f.unsqueeze(0)
        if q.shape != (self.num_envs, self.num_joints) or f.shape != (
            self.num_envs,
            self.future_frames,
            self.num_joints,
        ):
            raise ValueError(
                f"step expects q_now ({self.num_envs}, {self.num_joints}) and q_future ({self.num_envs}, "
                f"{self.future_frames}, {self.num_joints}), got {tuple(q.shape)} and {tuple(f.shape)}"
            )
        if self.history_frames:
            fresh = self._fresh.view(-1, 1, 1)
            self._hist = torch.where(fresh, q.unsqueeze(1).expand_as(self._hist), self._hist)
        self._fresh[:] = False
        x = torch.cat([self._hist, q.unsqueeze(1), f], dim=1).reshape(self.num_envs, 1, -1)
        w = self.step_window(x)
        if self.history_frames:
            self._hist = torch.cat([self._hist[:, 1:], q.unsqueeze(1)], dim=1)
        w = w[0] if single else w
        return w.cpu().numpy() if as_numpy else w

    @torch.no_grad()
    def step_window(self, x: torch.Tensor) -> torch.Tensor:
        """One step from a ready-made input x_t (B, 1, D) → w_t (B, K); advances the LSTM state."""
        w, (self._h, self._c) = self.model(x, (self._h, self._c))
        return w[:, 0]
