"""Kinematic replay: MuJoCo forward kinematics (``mj_kinematics``) of qpos frames, no dynamics.

The one place that sets ``qpos`` and calls ``mj_kinematics`` frame by frame. A replay returns plain arrays,
frames first: body frames (T, B, 3) / (T, B, 3, 3) for every model body (index = MuJoCo body id, 0 = world),
the poses of the geoms asked for, and the whole robot's centre of mass. MuJoCo has no batched kinematics call, so
the loop is one C call per frame plus array copies (a few µs a frame for the G1); everything after it is numpy.

Frames: MuJoCo's world frame (Z-up, metres); rotation matrices map body (or geom) axes to world axes;
quaternions wxyz. :func:`replay` also takes a per-frame hook for queries that need the posed ``MjData`` (contacts
by ``mj_collision``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from wmlabel import rotations as rot

_CAPSULE_TYPES = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))


@dataclass
class Replay:
    """Forward kinematics of T frames on one model.

    ``body_pos_m`` (T, B, 3) body origins, ``body_rot`` (T, B, 3, 3) body → world, ``body_com_m`` (T, B, 3) each
    body's own centre of mass (MuJoCo's ``xipos``), ``com_m`` (T, 3) the mass-weighted centre of all bodies;
    ``geom_ids`` (G,) the geoms replayed, ``geom_pos_m`` (T, G, 3) and ``geom_rot`` (T, G, 3, 3) their poses."""

    body_names: list[str]
    body_mass_kg: np.ndarray
    body_pos_m: np.ndarray
    body_rot: np.ndarray
    body_com_m: np.ndarray
    com_m: np.ndarray
    geom_ids: np.ndarray
    geom_pos_m: np.ndarray
    geom_rot: np.ndarray

    @property
    def num_frames(self) -> int:
        return len(self.body_pos_m)

    def body_index(self, names: str | Sequence[str]) -> int | list[int]:
        """Body id of a name, or the ids of a list of names (KeyError naming the first unknown one)."""
        if isinstance(names, str):
            if names not in self.body_names:
                raise KeyError(f"no body '{names}' in the model")
            return self.body_names.index(names)
        return [self.body_index(n) for n in names]

    def body_pos(self, names: str | Sequence[str]) -> np.ndarray:
        """World positions of the named bodies: (T, 3) for one name, (T, n, 3) for a list."""
        return self.body_pos_m[:, self.body_index(names)]

    def body_rotation(self, names: str | Sequence[str]) -> np.ndarray:
        """Body → world rotation matrices of the named bodies: (T, 3, 3) or (T, n, 3, 3)."""
        return self.body_rot[:, self.body_index(names)]

    def body_quat_wxyz(self, names: str | Sequence[str]) -> np.ndarray:
        """Body → world orientations (wxyz, continuous in time) of the named bodies: (T, 4) or (T, n, 4)."""
        return rot.quat_continuous(rot.quat_from_matrix(self.body_rotation(names)))


def pose(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> mujoco.MjData:
    """Set one frame's ``qpos`` (nq,) and place every body and geom (``mj_kinematics``); returns ``data``."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return data


def replay(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    *,
    geoms: Sequence[int] = (),
    data: mujoco.MjData | None = None,
    each_frame: Callable[[int, mujoco.MjData], None] | None = None,
) -> Replay:
    """Forward kinematics of every frame of ``qpos`` (T, nq) on ``model``.

    ``geoms``: geom ids whose poses to keep; ``data``: the ``MjData`` to use (a new one by default);
    ``each_frame(t, data)`` runs after frame t is posed (e.g. ``mj_collision`` and reading ``data.contact``)."""
    q = np.ascontiguousarray(qpos, dtype=np.float64).reshape(-1, model.nq)
    d = data if data is not None else mujoco.MjData(model)
    T, B = len(q), model.nbody
    ids = np.asarray(list(geoms), dtype=np.int64)
    xpos, xmat, xipos = np.empty((T, B, 3)), np.empty((T, B, 9)), np.empty((T, B, 3))
    gpos, gmat = np.empty((T, len(ids), 3)), np.empty((T, len(ids), 9))
    kinematics = mujoco.mj_kinematics
    for t in range(T):
        d.qpos[:] = q[t]
        kinematics(model, d)
        xpos[t], xmat[t], xipos[t] = d.xpos, d.xmat, d.xipos
        if len(ids):
            gpos[t], gmat[t] = d.geom_xpos[ids], d.geom_xmat[ids]
        if each_frame is not None:
            each_frame(t, d)
    mass = np.asarray(model.body_mass, dtype=np.float64).copy()
    return Replay(
        body_names=[model.body(b).name for b in range(B)],
        body_mass_kg=mass,
        body_pos_m=xpos,
        body_rot=xmat.reshape(T, B, 3, 3),
        body_com_m=xipos,
        com_m=np.einsum("b,tbk->tk", mass, xipos) / mass.sum(),
        geom_ids=ids,
        geom_pos_m=gpos,
        geom_rot=gmat.reshape(T, len(ids), 3, 3),
    )


def replay_motion(profile, motion, *, geoms: Sequence[int] = (), model: mujoco.MjModel | None = None) -> Replay:
    """:func:`replay` of a :class:`~wmlabel.motion.RobotMotion` of ``profile`` (on ``profile.model`` by default)."""
    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    return replay(profile.model if model is None else model, qpos, geoms=geoms)


def collision_geom_ids(model: mujoco.MjModel) -> list[int]:
    """Ids of the geoms that collide with something (contype or conaffinity set); visual geoms are left out."""
    return [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]


@dataclass
class GeomPoints:
    """Geoms as swept spheres: ``pos_m`` (T, S, 3) sample centres, ``radius_m`` (S,), ``geom`` (S,) the index into
    the replay's ``geom_ids`` each sample belongs to; ``ends_m`` (T, G, 2, 3) each geom's axis end points (equal for
    spheres, boxes and ellipsoids) and ``geom_radius_m`` (G,), ``geom_is_capsule`` (G,)."""

    pos_m: np.ndarray
    radius_m: np.ndarray
    geom: np.ndarray
    ends_m: np.ndarray
    geom_radius_m: np.ndarray
    geom_is_capsule: np.ndarray


def geom_points(model: mujoco.MjModel, rep: Replay, samples_per_capsule: int = 5) -> GeomPoints:
    """The replayed geoms as sample spheres: a capsule (or cylinder) ``samples_per_capsule`` points along its axis
    with its radius (2 = its end points); a sphere one point; a box or ellipsoid one point with its largest half
    size (a conservative bound)."""
    ids = rep.geom_ids
    types, size = model.geom_type[ids], model.geom_size[ids]
    caps = np.isin(types, _CAPSULE_TYPES)
    sphere = types == int(mujoco.mjtGeom.mjGEOM_SPHERE)
    radius = np.where(caps | sphere, size[:, 0], size.max(axis=1)) if len(ids) else np.zeros(0)
    half = np.where(caps, size[:, 1], 0.0) if len(ids) else np.zeros(0)
    axis = rep.geom_rot[..., 2] * half[None, :, None]
    ends = np.stack([rep.geom_pos_m - axis, rep.geom_pos_m + axis], axis=2)
    pos, rad, owner = [], [], []
    for i in range(len(ids)):
        n = samples_per_capsule if caps[i] else 1
        s = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
        pos.append(ends[:, i, 0][:, None] + s[None, :, None] * (ends[:, i, 1] - ends[:, i, 0])[:, None])
        rad.append(np.full(n, radius[i]))
        owner.append(np.full(n, i))
    T = rep.num_frames
    return GeomPoints(
        pos_m=np.concatenate(pos, axis=1) if pos else np.zeros((T, 0, 3)),
        radius_m=np.concatenate(rad) if rad else np.zeros(0),
        geom=np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64),
        ends_m=ends,
        geom_radius_m=np.asarray(radius, dtype=np.float64),
        geom_is_capsule=caps,
    )


def sole_geom_ids(profile, model: mujoco.MjModel | None = None) -> dict[str, list[int]]:
    """Per foot side (``"left"``, ``"right"``): the ids of its sole geoms in ``model`` (default ``profile.model``)."""
    m = profile.model if model is None else model
    return {side: [m.geom(g).id for g in foot.sole_geoms] for side, foot in profile.feet.items()}


def sole_points(profile, rep: Replay, model: mujoco.MjModel | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per foot side: the world end points (T, 2n, 3) of its n sole capsules and their radii (2n,), from a replay
    whose ``geoms`` include the sole geoms (:func:`sole_geom_ids`). The lowest sole surface point of a frame is
    ``min(points[..., 2] - radii)``."""
    m = profile.model if model is None else model
    where = {int(g): i for i, g in enumerate(rep.geom_ids)}
    out = {}
    for side, ids in sole_geom_ids(profile, m).items():
        missing = [m.geom(g).name for g in ids if g not in where]
        if missing:
            raise KeyError(f"sole geoms {missing} were not replayed (pass them in geoms=)")
        cols = [where[g] for g in ids]
        half = m.geom_size[ids, 1]
        axis = rep.geom_rot[:, cols][..., 2] * half[None, :, None]
        centre = rep.geom_pos_m[:, cols]
        pts = np.concatenate([centre + axis, centre - axis], axis=1)
        out[side] = (pts, np.tile(m.geom_size[ids, 0], 2))
    return out


__all__ = [
    "GeomPoints",
    "Replay",
    "collision_geom_ids",
    "geom_points",
    "pose",
    "replay",
    "replay_motion",
    "sole_geom_ids",
    "sole_points",
]
