"""The G1's pelvis and torso collision geoms as the demo design reads them, and the lying pose solved on them.

Frames: robot frame (Z-up, metres); the trunk geoms are given in the pelvis frame at the zero pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.design import (
    BACK_PRESS_M,
    G1_PELVIS_SPHERE_RADIUS_M,
    LIE_HINGE_GAP_M,
    LIE_MIN_HINGE_CLEARANCE_M,
    SEAT_PRESS_M,
)


@dataclass(frozen=True)
class TrunkGeom:
    """A G1 collision sphere/capsule in its body's frame at the zero pose (pelvis frame for the torso)."""

    centre: np.ndarray
    axis: np.ndarray
    half_length_m: float
    radius_m: float

    def signed_distance(self, root: np.ndarray, R: np.ndarray, n: np.ndarray, p0: np.ndarray) -> float:
        """Signed distance (m) of the geom, placed by root position/rotation, from the plane (n, p0)."""
        c = root + R @ self.centre
        a = R @ self.axis
        return float(n @ (c - p0) - abs(n @ a) * self.half_length_m - self.radius_m)


_G1_TRUNK_CACHE: dict = {}


def g1_trunk_geoms() -> dict[str, list[TrunkGeom]]:
    """The G1's pelvis and torso (incl. head) collision geoms in the pelvis frame, waist at zero — read
    from the robot model, so the design follows its collision shapes."""
    if not _G1_TRUNK_CACHE:
        import mujoco

        from wmlabel.robots import get_profile
        from wmlabel.robots.kinematics import collision_geom_ids, replay

        m = get_profile("g1_23dof").model
        sphere, capsule = int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        round_geoms = [g for g in collision_geom_ids(m) if int(m.geom_type[g]) in (sphere, capsule)]
        zero = np.zeros(m.nq)
        zero[3] = 1.0  # root at the origin, identity orientation: the world frame is the pelvis frame
        rep = replay(m, zero[None], geoms=round_geoms)
        for key, bname in (("pelvis", "pelvis"), ("torso", "torso_link")):
            b = m.body(bname).id
            out = []
            for i, g in enumerate(round_geoms):
                if m.geom_bodyid[g] != b:
                    continue
                hl = float(m.geom_size[g][1]) if int(m.geom_type[g]) == capsule else 0.0
                out.append(
                    TrunkGeom(
                        rep.geom_pos_m[0, i].copy(), rep.geom_rot[0, i, :, 2].copy(), hl, float(m.geom_size[g][0])
                    )
                )
            _G1_TRUNK_CACHE[key] = out
    return _G1_TRUNK_CACHE


def trunk_clearance(root: np.ndarray, recline: float, n: np.ndarray, p0: np.ndarray, part: str) -> float:
    """Lowest signed distance (m) of the G1's ``part`` ("pelvis" / "torso") geoms from a plane, pelvis
    and torso both reclined by ``recline`` (rad) about +y (waist pitch zero)."""
    R = rot.matrix_about("y", -recline)
    return min(g.signed_distance(root, R, n, p0) for g in g1_trunk_geoms()[part])


def lie_pose(theta: float, hinge_x: float, front_x: float, h: float, upright: bool = False) -> tuple[np.ndarray, float]:
    """Final G1 pose for lying back on a bed whose seat top is at ``h`` (from ``hinge_x`` to
    ``front_x``, robot frame) and whose back rest rises from the hinge at ``theta`` (rad):
    (root position (3,) m, recline (rad from vertical) of pelvis and torso).

    The trunk lies along the back rest (recline 90° − θ), the pelvis sphere pressed ``SEAT_PRESS_M``
    into the seat, and slides along the seat (never past ``LIE_MIN_HINGE_CLEARANCE_M`` in front of the
    hinge: it stays on the seat) until the trunk is pressed ``BACK_PRESS_M`` into the back rest. If the
    back rest is still out of reach there, the trunk reclines further until it touches; a flat back
    rest lifts the pose instead, so that nothing is deeper than the presses. ``upright``: the same slide
    for an upright trunk (recline 0, no further recline or lift): where a seated G1 meets the back rest."""
    up = np.array([0.0, 0.0, 1.0])
    seat_p0 = np.array([0.0, 0.0, h])
    n = np.array([math.sin(theta), 0.0, math.cos(theta)])
    back_p0 = np.array([hinge_x, 0.0, h])
    x_min = hinge_x + LIE_MIN_HINGE_CLEARANCE_M

    def back_gap(r, rec):
        return min(trunk_clearance(r, rec, n, back_p0, p) for p in ("pelvis", "torso")) + BACK_PRESS_M

    def on_seat(x, rec):  # the seat fixes the height (it is horizontal: the clearance is linear in z)
        r = np.array([x, 0.0, h])
        r[2] += -SEAT_PRESS_M - trunk_clearance(r, rec, up, seat_p0, "pelvis")
        return r

    recline = 0.0 if upright else math.pi / 2 - theta
    root = on_seat(hinge_x + G1_PELVIS_SPHERE_RADIUS_M + LIE_HINGE_GAP_M, recline)
    if theta > math.radians(5.0):
        for _ in range(8):  # slide back (or forward) until the back reaches the back rest
            root = on_seat(
                float(np.clip(root[0] - back_gap(root, recline) / math.sin(theta), x_min, front_x - 0.05)), recline
            )
        if upright:
            return root, recline
        step = math.radians(0.25)
        while back_gap(root, recline) > 1e-3 and recline < math.pi / 2:  # out of reach: recline further
            recline += step
            root = on_seat(root[0], recline)
    for _ in range(8):  # a flat back rest: lift until no deeper than BACK_PRESS_M
        gap = back_gap(root, recline)
        if gap > -1e-4 or math.cos(theta) < 0.05:
            break
        root[2] -= gap / math.cos(theta)
    return root, recline
