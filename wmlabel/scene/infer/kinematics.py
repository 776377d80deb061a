"""The robot's collision geometry over a clip, as scene inference reads it: body frames, geoms as swept spheres, CoM.

Frames: the robot's world frame (Z-up, metres, ground z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmlabel.motion import RobotMotion
from wmlabel.robots.kinematics import collision_geom_ids, geom_points, replay_motion

SAMPLES_PER_CAPSULE = 5  # points along a capsule's axis used for contact and clearance tests


@dataclass
class Kinematics:
    """Forward kinematics of a clip: per frame body origins/axes, collision geoms as swept spheres, CoM.

    Geoms are represented as sample points with a radius: a sphere is one point, a capsule
    (or cylinder) ``SAMPLES_PER_CAPSULE`` points along its axis, a box or ellipsoid one point with
    its largest half size (conservative). ``sample_pos_m`` (T, S, 3), ``sample_radius_m`` (S,),
    ``sample_geom`` (S,) geom id; ``body_pos_m`` (T, B, 3); ``body_rot`` (T, B, 3, 3) body → world;
    ``com_m`` (T, 3). ``capsule_ends_m`` (T, G, 2, 3) geom axis end points (equal for spheres)."""

    fps: float
    body_names: list[str]
    geom_names: list[str]
    geom_body: np.ndarray
    geom_radius_m: np.ndarray
    geom_is_capsule: np.ndarray
    body_pos_m: np.ndarray
    body_rot: np.ndarray
    capsule_ends_m: np.ndarray
    sample_pos_m: np.ndarray
    sample_radius_m: np.ndarray
    sample_geom: np.ndarray
    com_m: np.ndarray
    sole_geoms: np.ndarray  # geom ids of the feet's soles

    def body_id(self, name: str) -> int:
        return self.body_names.index(name)

    def geoms_of(self, bodies) -> list[int]:
        ids = {self.body_id(b) for b in bodies if b in self.body_names}
        return [g for g in range(len(self.geom_names)) if int(self.geom_body[g]) in ids]


def forward_kinematics(motion: RobotMotion, profile) -> Kinematics:
    """``mj_kinematics`` per frame of ``motion`` on ``profile``'s robot (no scene, no dynamics)."""
    m = profile.model
    collide = collision_geom_ids(m)
    rep = replay_motion(profile, motion, geoms=collide)
    pts = geom_points(m, rep, SAMPLES_PER_CAPSULE)
    names = [m.geom(g).name for g in collide]
    sole = np.array([names.index(g) for g in profile.sole_geoms if g in names], dtype=np.int64)
    return Kinematics(
        fps=float(motion.fps),
        body_names=rep.body_names,
        geom_names=names,
        geom_body=np.asarray(m.geom_bodyid[collide]),
        geom_radius_m=pts.geom_radius_m,
        geom_is_capsule=pts.geom_is_capsule,
        body_pos_m=rep.body_pos_m,
        body_rot=rep.body_rot,
        capsule_ends_m=pts.ends_m,
        sample_pos_m=pts.pos_m,
        sample_radius_m=pts.radius_m,
        sample_geom=pts.geom,
        com_m=rep.com_m,
        sole_geoms=sole,
    )
