"""Physics back ends of the tracking environment: one interface, C MuJoCo or MuJoCo Warp behind it.

``G1TrackingEnv`` keeps everything that defines the task (observations, rewards, terminations,
randomisation draws, action delay, pushes, WM gating) and talks to physics only through
:class:`PhysicsBackend`, so the two back ends cannot drift apart in what they simulate:

* :class:`CpuBackend` — one ``MjModel`` copy per environment (``TrackingSim``), stepped by MuJoCo's
  threaded ``rollout``, a Python thread pool or a loop (``EnvConfig.stepping``);
* ``WarpBackend`` (``warp_backend.py``) — every environment a world of one batched MuJoCo Warp model.

Arrays are numpy, environments first; ``ids`` index environments. Gains are the *effective* servo
gains (motor strength × torque gate × randomised Kp/Kd), the same numbers both back ends write.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Protocol

import mujoco
import numpy as np

from .mujoco_env import TrackingSim
from .terminations import CONTACT_DISTANCE_M

BACKENDS = ("cpu", "warp")
# The C stepping that bench/env.py measured fastest on the 2-core development machine (see docs/env.md).
AUTO_STEPPING = "rollout"


class PhysicsBackend(Protocol):
    """What the environment needs from a physics engine (N environments, K actuated joints)."""

    stepping: str  # a name for logs/benchmarks: "rollout" | "threads" | "loop" | "warp"

    def set_gains(self, ids: np.ndarray, kp: np.ndarray, kd: np.ndarray, effort_nm: np.ndarray | None = None) -> None:
        """Servo gains (len(ids), K): force = clip(kp·(q* − q) − kd·q̇, ±effort_nm) (N m/rad, N m s/rad, N m);
        ``effort_nm`` None keeps the joints' current actuator force range."""

    def set_domain(
        self,
        ids: np.ndarray,
        mass_scale: np.ndarray,
        com_offset_m: np.ndarray,
        com_bodies: np.ndarray,
        friction: np.ndarray,
    ) -> None:
        """Per-environment masses (len(ids), nbody) ×, CoM offsets (len(ids), C, 3) m on ``com_bodies``,
        friction (len(ids),)."""

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Reset those environments' physics (solver warm start, forces) to (qpos, qvel); kinematics updated."""

    def step(self, targets: np.ndarray, wrench: np.ndarray) -> None:
        """All environments: ``targets.shape[1]`` physics steps with target angles (N, dec, K) rad and a world
        wrench (N, 6) — force N, torque N m — on the push body; kinematics (xpos, xquat) updated to the final state."""

    def read(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(qpos (n, nq), qvel (n, nv), xpos (n, nbody, 3) m world, xquat (n, nbody, 4) wxyz world) as numpy."""

    def contact_counts(self) -> np.ndarray:
        """(N,) number of contacts MuJoCo currently holds per environment."""

    def ground_contact(self, excluded_bodies: np.ndarray) -> np.ndarray:
        """(N,) whether a robot body not in the (nbody,) mask ``excluded_bodies`` touches the ground plane now."""

    def close(self) -> None:
        """Release threads / device memory."""


def make_backend(
    name: str, base_model: mujoco.MjModel, profile, cfg, num_envs: int, device: str = "cpu"
) -> PhysicsBackend:
    """The back end called ``name`` ("cpu" or "warp") for ``num_envs`` copies of ``base_model``."""
    if name == "cpu":
        return CpuBackend(base_model, profile, cfg, num_envs)
    if name == "warp":
        from .warp_backend import WarpBackend

        return WarpBackend(base_model, profile, cfg, num_envs, device=device)
    raise ValueError(f"unknown physics backend '{name}' ({', '.join(BACKENDS)})")


class CpuBackend:
    """C MuJoCo, one ``TrackingSim`` per environment."""

    def __init__(self, base_model: mujoco.MjModel, profile, cfg, num_envs: int):
        self.cfg = cfg
        self.base_model = base_model
        self.sims = [TrackingSim(base_model, profile, cfg) for _ in range(num_envs)]
        self._jnt_ids = np.array([base_model.joint(n).id for n in profile.joint_names])
        self.stepping = AUTO_STEPPING if cfg.stepping == "auto" else cfg.stepping
        if self.stepping not in ("rollout", "threads", "loop"):
            raise ValueError(f"unknown stepping back end '{self.stepping}' (rollout, threads, loop, auto)")
        self.num_threads = cfg.num_threads or (os.cpu_count() or 1)
        self._pool = ThreadPoolExecutor(self.num_threads) if self.stepping == "threads" else None
        if self.stepping == "rollout":
            from mujoco import rollout

            self._scratch = [mujoco.MjData(base_model) for _ in range(self.num_threads)]
            self._models = [s.model for s in self.sims]
            self._xfrc_col = base_model.nu + 6 * self.sims[0].push_body
            # Buffers reused every control step (rollout's checks skipped: the shapes are fixed here).
            n = len(self.sims)
            self._rollout = rollout.Rollout(nthread=self.num_threads)
            self._ctrl = np.zeros((n, cfg.decimation, base_model.nu + 6 * base_model.nbody))
            self._out = np.zeros((n, cfg.decimation, self.sims[0].state_size))
            self._sensor = np.zeros((n, cfg.decimation, base_model.nsensordata))

    def set_gains(self, ids, kp, kd, effort_nm=None) -> None:
        for j, i in enumerate(ids):
            self.sims[i].set_gains(kp[j], kd[j])
            if effort_nm is not None:
                self.sims[i].model.jnt_actfrcrange[self._jnt_ids] = np.stack([-effort_nm[j], effort_nm[j]], axis=1)

    def set_domain(self, ids, mass_scale, com_offset_m, com_bodies, friction) -> None:
        for j, i in enumerate(ids):
            self.sims[i].apply_randomization(mass_scale[j], com_offset_m[j], com_bodies, float(friction[j]))

    def set_state(self, ids, qpos, qvel) -> None:
        for j, i in enumerate(ids):
            self.sims[i].set_state(qpos[j], qvel[j])

    def read(self, ids):
        ds = [self.sims[i].data for i in ids]
        return (
            np.array([d.qpos for d in ds]),
            np.array([d.qvel for d in ds]),
            np.array([d.xpos for d in ds]),
            np.array([d.xquat for d in ds]),
        )

    def contact_counts(self) -> np.ndarray:
        return np.array([s.data.ncon for s in self.sims], dtype=np.int64)

    def ground_contact(self, excluded_bodies: np.ndarray) -> np.ndarray:
        out = np.zeros(len(self.sims), dtype=bool)
        ground = self._ground_geom
        for i, s in enumerate(self.sims):
            mujoco.mj_collision(s.model, s.data)  # the rollout leaves no contact list for the final state
            c = s.data.contact
            n = s.data.ncon
            if n == 0:
                continue
            g1, g2, dist = c.geom1[:n], c.geom2[:n], c.dist[:n]
            other = np.where(g1 == ground, g2, np.where(g2 == ground, g1, -1))
            hit = (other >= 0) & (dist <= CONTACT_DISTANCE_M)
            bodies = s.model.geom_bodyid[other[hit]]
            out[i] = bool(np.any((bodies > 0) & ~excluded_bodies[bodies]))
        return out

    @property
    def _ground_geom(self) -> int:
        return mujoco.mj_name2id(self.base_model, mujoco.mjtObj.mjOBJ_GEOM, "ground")

    def step(self, targets: np.ndarray, wrench: np.ndarray) -> None:
        if self.stepping == "rollout":
            self._step_rollout(targets, wrench)
        elif self.stepping == "threads":
            chunks = np.array_split(np.arange(len(self.sims)), self.num_threads)

            def run(ids):
                for i in ids:
                    self.sims[i].step(targets[i], wrench[i])

            list(self._pool.map(run, [c for c in chunks if len(c)]))
        else:
            for i, sim in enumerate(self.sims):
                sim.step(targets[i], wrench[i])

    def _step_rollout(self, targets: np.ndarray, wrench: np.ndarray) -> None:
        dec = targets.shape[1]
        ctrl = self._ctrl[:, :dec]
        ctrl[:, :, self.sims[0].act] = targets
        ctrl[:, :, self._xfrc_col : self._xfrc_col + 6] = wrench[:, None, :]
        spec = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
        init = np.stack([s.get_state() for s in self.sims])  # each sim's data is the truth (tests set it too)
        warm = np.stack([s.data.qacc_warmstart for s in self.sims])
        state = self._out[:, :dec]
        self._rollout.rollout(self._models, self._scratch, init, ctrl, control_spec=spec, nstep=dec,
                              initial_warmstart=warm, state=state, sensordata=self._sensor[:, :dec], skip_checks=True)
        for i, s in enumerate(self.sims):
            s.load_state(state[i, -1])
            s.data.ctrl[s.act] = targets[i, -1]
            s.data.xfrc_applied[s.push_body] = wrench[i]
            mujoco.mj_kinematics(s.model, s.data)

    def close(self) -> None:
        if getattr(self, "_rollout", None) is not None:
            self._rollout.close()
            self._rollout = None
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
