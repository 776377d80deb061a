"""MuJoCo Warp physics back end: every environment is one world of a single batched model (``nworld``).

The model is the same ``build_sim_model`` output the C back end copies per environment (PD servos in the
actuators, ``implicitfast``, 5 ms), uploaded once with ``mujoco_warp.put_model``. Per-environment
parameters are *batched model fields*: ``put_model(..., batch_sizes={field: N})`` gives these fields a
leading world dimension (MuJoCo Warp fields whose array spec starts with ``*``), and each world reads its
own row:

=====================  ===================  =====================================================
field                  shape                written by
=====================  ===================  =====================================================
``body_mass``          (N, nbody)           link-mass randomisation
``body_inertia``       (N, nbody, 3)        scaled with the mass (as the C back end does)
``body_ipos``          (N, nbody, 3)        CoM offsets
``geom_friction``      (N, ngeom, 3)        ground friction (column 0, every geom: MuJoCo takes the max)
``actuator_gainprm``   (N, nu, 10)          effective Kp (strength × gate × Kp scale)
``actuator_biasprm``   (N, nu, 10)          −Kp, −Kd
``jnt_actfrcrange``    (N, njnt, 2)         effort range ±w·effort (torque gate after the clip)
=====================  ===================  =====================================================

Action delay and pushes need nothing from the engine: the environment hands per-physics-step targets
(N, decimation, K) and a wrench (N, 6) on the push body, written into ``ctrl`` and ``xfrc_applied`` before each of the
``decimation`` ``mujoco_warp.step`` calls.

Every Warp array the environment touches is viewed as a torch tensor with ``wp.to_torch`` (no copy; on a
GPU the tensors live on the same CUDA device), and writes go through those views. The environment's task
code (observations, rewards) is numpy, so ``read`` copies qpos, qvel, xpos, xquat to the host once per
control step (a few hundred floats per environment) — see docs/scale.md for what that costs.

Terrain heights need no Warp ray casts: the scene is static and ``HeightMap`` samples it once on the
host at construction (``mj_ray`` on the scene-only model), which is exact for the box scenes and shared
by both back ends.

Sizes: ``njmax`` (constraint rows per world) defaults to 512 — 23 joint limits plus up to ~120 pyramidal
contact rows (4 per capsule–plane contact) when a fallen robot lies on the ground; MuJoCo Warp's default
(64 for this model) overflows as soon as both feet are down. ``nconmax`` (contacts per world) defaults to 96.
"""

from __future__ import annotations

import contextlib

import numpy as np
import torch

from .mujoco_env import actuator_ids
from .terminations import CONTACT_DISTANCE_M

BATCHED_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "geom_friction",
    "actuator_gainprm",
    "actuator_biasprm",
    "jnt_actfrcrange",
)
DEFAULT_NJMAX = 512
DEFAULT_NCONMAX = 96


def warp_device(torch_device: str) -> str:
    """Warp device matching the environment's torch device: "cuda:k" for CUDA, else Warp's CPU device."""
    d = torch.device(torch_device)
    if d.type == "cuda":
        return f"cuda:{d.index if d.index is not None else torch.cuda.current_device()}"
    return "cpu"


class WarpBackend:
    """N environments as N worlds of one MuJoCo Warp model (implements ``backend.PhysicsBackend``)."""

    stepping = "warp"

    def __init__(
        self,
        base_model,
        profile,
        cfg,
        num_envs: int,
        device: str = "cpu",
        njmax: int | None = None,
        nconmax: int | None = None,
    ):
        import mujoco
        import warp as wp

        wp.config.log_level = 30  # warnings only (Warp 1.19's logger): no banner, no line per kernel module loaded
        import mujoco_warp as mjw

        wp.init()
        self.wp, self.mjw = wp, mjw
        self.device = warp_device(device)
        self.num_envs = N = int(num_envs)
        self.base_model = base_model
        self.act = torch.as_tensor(actuator_ids(base_model, profile), dtype=torch.long)
        self.jnt = torch.as_tensor([base_model.joint(n).id for n in profile.joint_names], dtype=torch.long)
        self.push_body = base_model.body(cfg.pushes.body).id
        self.geom_bodyid = base_model.geom_bodyid.copy()
        self.ground_geom = mujoco.mj_name2id(base_model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        njmax = int(njmax or DEFAULT_NJMAX)
        nconmax = int(nconmax or DEFAULT_NCONMAX)
        self.nominal = {
            "body_mass": base_model.body_mass.copy(),
            "body_inertia": base_model.body_inertia.copy(),
            "body_ipos": base_model.body_ipos.copy(),
        }
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(base_model, batch_sizes={f: N for f in BATCHED_FIELDS})
            d0 = mujoco.MjData(base_model)
            mujoco.mj_forward(base_model, d0)
            self.d = mjw.put_data(base_model, d0, nworld=N, njmax=njmax, nconmax=nconmax)
        self.njmax, self.nconmax = njmax, nconmax
        t = wp.to_torch
        m, d = self.m, self.d
        # Zero-copy torch views of the batched model fields and the state.
        self.mass, self.inertia, self.ipos = t(m.body_mass), t(m.body_inertia), t(m.body_ipos)
        self.friction, self.gainprm, self.biasprm = t(m.geom_friction), t(m.actuator_gainprm), t(m.actuator_biasprm)
        self.frcrange = t(m.jnt_actfrcrange)  # (N, njnt, 2)
        self.qpos, self.qvel, self.ctrl = t(d.qpos), t(d.qvel), t(d.ctrl)
        self.xfrc = t(d.xfrc_applied)  # (N, nbody, 6): force then torque, world frame, like MjData
        self.xpos, self.xquat = t(d.xpos), t(d.xquat)
        self.tdev = self.qpos.device
        self._reset_mask = wp.zeros(N, dtype=bool, device=self.device)
        self._reset_mask_t = t(self._reset_mask)
        self.act, self.jnt = self.act.to(self.tdev), self.jnt.to(self.tdev)
        # On a GPU, Warp launches on torch's current stream, so kernels and the torch-view writes stay ordered.
        self._stream = wp.stream_from_torch(torch.cuda.current_stream(self.tdev)) if self.tdev.type == "cuda" else None

    def _on_stream(self):
        return self.wp.ScopedStream(self._stream) if self._stream is not None else contextlib.nullcontext()

    # ----------------------------------------------------------- helpers
    def _t(self, x, dtype=None) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x), dtype=dtype or self.qpos.dtype, device=self.tdev)

    def _ids(self, ids) -> torch.Tensor:
        return torch.as_tensor(np.asarray(ids), dtype=torch.long, device=self.tdev)

    # ----------------------------------------------------------- parameters
    def set_gains(self, ids, kp, kd, effort_nm=None) -> None:
        i = self._ids(ids)[:, None]
        a = self.act[None, :]
        kp, kd = self._t(kp), self._t(kd)
        self.gainprm[i, a, 0] = kp
        self.biasprm[i, a, 0] = 0.0
        self.biasprm[i, a, 1] = -kp
        self.biasprm[i, a, 2] = -kd
        if effort_nm is not None:
            e = self._t(effort_nm)
            j = self.jnt[None, :]
            self.frcrange[i, j, 0] = -e
            self.frcrange[i, j, 1] = e

    def set_domain(self, ids, mass_scale, com_offset_m, com_bodies, friction) -> None:
        i = self._ids(ids)
        s = self._t(mass_scale)
        self.mass[i] = self._t(self.nominal["body_mass"])[None] * s
        self.inertia[i] = self._t(self.nominal["body_inertia"])[None] * s[:, :, None]
        ipos = self._t(self.nominal["body_ipos"]).expand(len(i), -1, -1).clone()
        if len(com_bodies):
            ipos[:, self._ids(com_bodies)] += self._t(com_offset_m)
        self.ipos[i] = ipos
        self.friction[i, :, 0] = self._t(friction)[:, None]

    # ------------------------------------------------------------ state
    def set_state(self, ids, qpos, qvel) -> None:
        """``mujoco_warp.reset_data`` on those worlds (as ``mj_resetData``), then qpos/qvel and kinematics."""
        i = self._ids(ids)
        self._reset_mask_t.zero_()
        self._reset_mask_t[i] = True
        with self._on_stream():
            self.mjw.reset_data(self.m, self.d, reset=self._reset_mask)
        self.qpos[i] = self._t(qpos)
        self.qvel[i] = self._t(qvel)
        with self._on_stream():
            # Kinematics of every world: a pure function of qpos, so the others' xpos are unchanged.
            self.mjw.kinematics(self.m, self.d)

    def step(self, targets: np.ndarray, wrench: np.ndarray) -> None:
        tg = self._t(targets)
        self.xfrc[:, self.push_body] = self._t(wrench)
        a = self.act
        with self._on_stream():
            for k in range(tg.shape[1]):
                self.ctrl[:, a] = tg[:, k]
                self.mjw.step(self.m, self.d)
            # mj_step leaves xpos at the state *before* integration; the task reads the state after it.
            self.mjw.kinematics(self.m, self.d)

    def read(self, ids):
        i = self._ids(ids)
        return tuple(x[i].double().cpu().numpy() for x in (self.qpos, self.qvel, self.xpos, self.xquat))

    def contact_counts(self) -> np.ndarray:
        n = int(self.d.nacon.numpy()[0])
        world = self.wp.to_torch(self.d.contact.worldid)[:n].long()
        return torch.bincount(world, minlength=self.num_envs).cpu().numpy().astype(np.int64)

    def ground_contact(self, excluded_bodies: np.ndarray) -> np.ndarray:
        """From the contact list of the last physics step's collision pass (5 ms before the read state)."""
        n = int(self.d.nacon.numpy()[0])
        out = np.zeros(self.num_envs, dtype=bool)
        if n == 0:
            return out
        c = self.d.contact
        geom = self.wp.to_torch(c.geom)[:n].cpu().numpy()
        dist = self.wp.to_torch(c.dist)[:n].cpu().numpy()
        world = self.wp.to_torch(c.worldid)[:n].cpu().numpy()
        ground = self.ground_geom
        other = np.where(geom[:, 0] == ground, geom[:, 1], np.where(geom[:, 1] == ground, geom[:, 0], -1))
        hit = (other >= 0) & (dist <= CONTACT_DISTANCE_M)
        bodies = self.geom_bodyid[other[hit]]
        fell = (bodies > 0) & ~excluded_bodies[bodies]
        out[world[hit][fell]] = True
        return out

    def close(self) -> None:
        self.m = self.d = None
