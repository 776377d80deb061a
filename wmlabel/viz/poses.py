"""What the viewer draws, as plain arrays: collision-geom poses by forward kinematics, body label states.

No rerun here: these are pure functions of a motion (and its labels) that the rerun logger and the
tests both call. World frame Z-up, metres, quaternions wxyz unless a name says xyzw.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from wmlabel.geometry import runs_of_true
from wmlabel.robots.kinematics import collision_geom_ids, replay_motion
from wmlabel.rotations import quat_from_matrix, quat_rotate

# Body label states (one byte per body and frame).
STATE_UNLABELLED = 0  # the file has no labels: grey
STATE_ACTIVE = 1  # blue, as in the paper's figure
STATE_WEIGHTLESS = 2  # red

# RGB of each state, indexed by the state code.
STATE_COLORS_RGB = np.array([[150, 150, 150], [40, 110, 220], [220, 45, 40]], dtype=np.uint8)


@dataclass
class GeomSet:
    """The robot's collision primitives of one kind, in a fixed order, posed for every frame.

    Capsules follow MuJoCo: ``size = [radius, half_length]`` along the geom's local z axis.
    Spheres have ``size = [radius]`` and no length (``half_length_m`` is zero).
    """

    names: list[str]  # geom names
    body_ids: np.ndarray  # (G,) body id of each geom (model body index)
    radius_m: np.ndarray  # (G,)
    half_length_m: np.ndarray  # (G,)
    pos_m: np.ndarray  # (T, G, 3) geom centre, world
    quat_wxyz: np.ndarray  # (T, G, 4) geom frame -> world

    def capsule_start_m(self) -> np.ndarray:
        """(T, G, 3) centre of the capsule's lower cap sphere (local z = -half_length).

        rerun draws a capsule from its origin along +z for ``length``; MuJoCo centres it.
        """
        axis = _local_z(self.quat_wxyz)
        return self.pos_m - axis * self.half_length_m[None, :, None]


@dataclass
class RobotPoses:
    """Forward-kinematics results for a whole clip."""

    capsules: GeomSet
    spheres: GeomSet
    body_names: list[str]  # model body names, index = body id (0 = world)
    com_pos_m: np.ndarray  # (T, 3) whole-robot centre of mass, world


def _local_z(quat_wxyz: np.ndarray) -> np.ndarray:
    """The local z axis in world axes of each wxyz quaternion (..., 4) -> (..., 3)."""
    return quat_rotate(quat_wxyz, np.array([0.0, 0.0, 1.0]))


def collision_geoms(model: mujoco.MjModel) -> tuple[list[int], list[int]]:
    """Ids of the collision capsules and spheres of a robot model (geoms that collide with something)."""
    caps, sph = [], []
    for g in collision_geom_ids(model):  # purely visual geoms are not part of the labelling geometry
        t = int(model.geom_type[g])
        if t == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            caps.append(g)
        elif t == int(mujoco.mjtGeom.mjGEOM_SPHERE):
            sph.append(g)
    return caps, sph


def robot_poses(profile, motion) -> RobotPoses:
    """Pose every collision capsule/sphere of ``profile``'s model at every frame of ``motion``.

    Uses ``mj_kinematics`` (no dynamics) on the robot-only model: the scene does not change where the robot's
    geoms are.
    """
    model = profile.model
    caps, sph = collision_geoms(model)
    ids = caps + sph
    rep = replay_motion(profile, motion, geoms=ids)
    T = rep.num_frames
    pos, com = rep.geom_pos_m, rep.com_m
    quat = quat_from_matrix(rep.geom_rot) if ids else np.zeros((T, 0, 4))
    body_names = rep.body_names

    def subset(sel: slice, kind_ids: list[int], has_length: bool) -> GeomSet:
        size = model.geom_size[kind_ids] if kind_ids else np.zeros((0, 3))
        return GeomSet(
            names=[model.geom(g).name or f"geom{g}" for g in kind_ids],
            body_ids=np.asarray(model.geom_bodyid[kind_ids], dtype=np.int64) if kind_ids else np.zeros(0, np.int64),
            radius_m=np.asarray(size[:, 0], dtype=np.float64),
            half_length_m=np.asarray(size[:, 1], dtype=np.float64)
            if has_length and kind_ids
            else np.zeros(len(kind_ids)),
            pos_m=pos[:, sel],
            quat_wxyz=quat[:, sel],
        )

    return RobotPoses(
        capsules=subset(slice(0, len(caps)), caps, True),
        spheres=subset(slice(len(caps), len(ids)), sph, False),
        body_names=body_names,
        com_pos_m=com,
    )


def body_joint_index(profile) -> np.ndarray:
    """(nbody,) profile-joint index whose label state each model body shows; -1 for the world body.

    A body's state is that of the joint that moves it (``profile.joint_of_body``); the root body
    (pelvis) has no joint of its own and shows the waist joint's state: the waist is always in A(t),
    so the pelvis stays blue.
    """
    model = profile.model
    index = {n: i for i, n in enumerate(profile.joint_names)}
    out = np.full(model.nbody, -1, dtype=np.int64)
    for b in range(1, model.nbody):
        joint = profile.joint_of_body(model.body(b).name) or profile.waist_joint
        out[b] = index[joint]
    return out


def joint_states(wm_target: np.ndarray) -> np.ndarray:
    """(T, K) state codes from the WM target: 0 (weightless) inside the interval -> red, else blue."""
    return np.where(np.asarray(wm_target) < 0.5, STATE_WEIGHTLESS, STATE_ACTIVE).astype(np.uint8)


def body_states(profile, wm_target: np.ndarray | None, num_frames: int) -> np.ndarray:
    """(T, nbody) state code of every model body; all unlabelled (grey) when ``wm_target`` is None."""
    model = profile.model
    if wm_target is None:
        return np.zeros((num_frames, model.nbody), dtype=np.uint8)
    js = joint_states(wm_target)
    idx = body_joint_index(profile)
    out = np.full((num_frames, model.nbody), STATE_ACTIVE, dtype=np.uint8)
    out[:, 1:] = js[:, idx[1:]]
    return out


def blend_colors(level: np.ndarray) -> np.ndarray:
    """RGB (..., 3) between red (level 0, relaxed) and blue (level 1, active) for predicted levels."""
    a = np.clip(np.asarray(level, dtype=np.float64), 0.0, 1.0)[..., None]
    red = STATE_COLORS_RGB[STATE_WEIGHTLESS].astype(np.float64)
    blue = STATE_COLORS_RGB[STATE_ACTIVE].astype(np.float64)
    return np.round(red + a * (blue - red)).astype(np.uint8)


def intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open [start, stop) frame ranges where a boolean mask is true (:func:`wmlabel.geometry.runs_of_true`)."""
    return runs_of_true(mask)
