"""Kinematic replay: robot–scene contacts and the centre of mass per frame, with MuJoCo.

Per frame the motion's ``qpos`` is set, ``mj_kinematics`` places the bodies and ``mj_collision``
finds robot–scene geom pairs closer than the contact distance: the scene geoms get a collision
margin equal to the contact distance (MuJoCo takes the larger margin of a pair), and the
contype/conaffinity bits of the robot MJCF and the scene (robot 1/2, scene 2/1) leave only
robot–scene pairs, so no robot self-pairs are ever tested. No dynamics are computed. MuJoCo's mid-phase
(the per-body bounding-volume tree) is switched off: with the margin on the scene side only it drops
pairs well inside the margin (a pelvis sphere 4–10 mm above a seat box reported no contact for three
frames of a real sit-down); the robot's bodies have few geoms each, so the broad phase alone costs
little.

Frames: world, Z-up, metres. Contact points are MuJoCo's (midway between the two surfaces);
normals point from the scene into the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from wmlabel.robots.kinematics import replay
from wmlabel.scene.model import GROUND_NAME, Scene, build_model, scene_geom_ids


@dataclass
class ContactFrames:
    """Raw contacts of a replay, flat over frames (sorted by frame), plus per-frame CoM.

    ``frame`` (n,), ``body`` (n,) robot body id, ``geom`` (n,) robot geom id, ``scene_geom`` (n,)
    scene geom id, ``pos_m`` (n, 3), ``normal`` (n, 3) scene → robot, ``dist_m`` (n,) signed
    distance (negative = penetration); ``com_pos_m`` (T, 3)."""

    num_frames: int
    frame: np.ndarray
    body: np.ndarray
    geom: np.ndarray
    scene_geom: np.ndarray
    pos_m: np.ndarray
    normal: np.ndarray
    dist_m: np.ndarray
    com_pos_m: np.ndarray

    def body_mask(self, num_bodies: int) -> np.ndarray:
        """(T, num_bodies) bool: body b has at least one contact in frame t."""
        mask = np.zeros((self.num_frames, num_bodies), dtype=bool)
        mask[self.frame, self.body] = True
        return mask

    def body_distance_m(self, num_bodies: int) -> np.ndarray:
        """(T, num_bodies) signed distance (m) of each body's nearest contact in each frame; +inf where the body
        has none within the replay's collision margin."""
        dist = np.full((self.num_frames, num_bodies), np.inf)
        np.minimum.at(dist, (self.frame, self.body), self.dist_m)
        return dist


class ContactReplay:
    """A MuJoCo model of ``profile`` in ``scene`` set up for kinematic contact queries.

    Build once per (profile, scene, contact distance); :meth:`run` replays any number of clips."""

    def __init__(self, profile, scene: Scene, contact_distance_m: float = 0.02):
        self.profile = profile
        self.scene = scene
        self.contact_distance_m = float(contact_distance_m)
        self.model = build_model(profile, scene)
        m = self.model
        self.scene_geoms = scene_geom_ids(m)  # geom id → scene element name
        for g in self.scene_geoms:
            m.geom_margin[g] = contact_distance_m
            m.geom_gap[g] = 0.0
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
        self.data = mujoco.MjData(m)
        self.body_names = [m.body(b).name for b in range(m.nbody)]
        self.body_mass = np.asarray(m.body_mass, dtype=np.float64).copy()
        self.total_mass_kg = float(self.body_mass.sum())
        self.geom_body = np.asarray(m.geom_bodyid, dtype=np.int64).copy()
        self.is_scene_geom = np.zeros(m.ngeom, dtype=bool)
        self.is_scene_geom[list(self.scene_geoms)] = True
        self.ground_geom = next((g for g, n in self.scene_geoms.items() if n == GROUND_NAME), -1)

    def run(self, qpos: np.ndarray) -> ContactFrames:
        """Replay ``qpos`` (T, nq) frame by frame: kinematics, then ``mj_collision`` for the contacts."""
        m = self.model
        frames: list[tuple[int, int]] = []
        geoms: list[np.ndarray] = []
        pos: list[np.ndarray] = []
        frm: list[np.ndarray] = []
        dist: list[np.ndarray] = []
        collide = mujoco.mj_collision

        def contacts(t: int, d: mujoco.MjData) -> None:
            collide(m, d)
            n = d.ncon
            if n:
                c = d.contact
                frames.append((t, n))
                geoms.append(c.geom.copy())
                pos.append(c.pos.copy())
                frm.append(c.frame[:, :3].copy())
                dist.append(c.dist.copy())

        rep = replay(m, qpos, data=self.data, each_frame=contacts)
        T, com = rep.num_frames, rep.com_m
        if not frames:
            z3 = np.zeros((0, 3))
            zi = np.zeros(0, dtype=np.int64)
            return ContactFrames(T, zi, zi, zi, zi, z3, z3, np.zeros(0), com)
        frame = np.concatenate([np.full(n, t, dtype=np.int64) for t, n in frames])
        g = np.concatenate(geoms).astype(np.int64)
        p = np.concatenate(pos)
        nrm = np.concatenate(frm)
        dd = np.concatenate(dist)
        first_is_scene = self.is_scene_geom[g[:, 0]]
        robot_geom = np.where(first_is_scene, g[:, 1], g[:, 0])
        scene_geom = np.where(first_is_scene, g[:, 0], g[:, 1])
        # MuJoCo's frame[0:3] points from geom1 to geom2; we want scene → robot.
        normal = np.where(first_is_scene[:, None], nrm, -nrm)
        return ContactFrames(T, frame, self.geom_body[robot_geom], robot_geom, scene_geom, p, normal, dd, com)
