"""The neutral SMPL skeleton the demo poses, smooth timing, and clips from global segment rotations.

World frame Z-up, facing +x, left = +y; rotations are matrices (segment rest-in-world axes → world).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.clip import SmplClip
from wmlabel.demo.design import SMPL_WORLD


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope at both ends (C¹): 3x² − 2x³ on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return smoothstep((t - t0) / max(t1 - t0, 1e-9))


def time_grid(duration_s: float, fps: float) -> np.ndarray:
    return np.arange(int(round(duration_s * fps))) / fps


class SmplBody:
    """Neutral SMPL skeleton helpers: rest joints in world axes, local rotations from global ones."""

    def __init__(self):
        from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS, neutral_skeleton

        self.skel = neutral_skeleton()
        self.names = list(SMPL_JOINT_NAMES)
        self.parents = list(SMPL_PARENTS)
        self.J = self.skel.rest_joints_m @ SMPL_WORLD.T  # rest joints, world axes (facing +x)

    def idx(self, name: str) -> int:
        return self.names.index(name)

    def bone(self, child: str) -> np.ndarray:
        """Rest vector parent → child, world axes."""
        c = self.idx(child)
        return self.J[c] - self.J[self.parents[c]]

    def poses_from_globals(self, R_world: dict[str, np.ndarray], T: int) -> np.ndarray:
        """Global segment rotations (world ← rest-in-world-axes) → SMPL local axis-angles (T, 72).

        Joints not given inherit their parent's global rotation (local identity)."""
        G = np.empty((T, 24, 3, 3))
        for i, n in enumerate(self.names):
            if n in R_world:
                G[:, i] = np.broadcast_to(R_world[n], (T, 3, 3))
            else:
                G[:, i] = G[:, self.parents[i]] if self.parents[i] >= 0 else np.eye(3)
        # SMPL global = R_world · SMPL_WORLD (SMPL rest axes turned to face +x)
        S = G @ SMPL_WORLD
        L = np.empty_like(S)
        L[:, 0] = S[:, 0]
        for i in range(1, 24):
            L[:, i] = np.swapaxes(S[:, self.parents[i]], -1, -2) @ S[:, i]
        aa = rot.quat_to_rotvec(rot.quat_from_matrix(L.reshape(-1, 3, 3))).reshape(T, 72)
        return aa

    def fk(self, poses: np.ndarray, trans: np.ndarray) -> np.ndarray:
        from wmlabel.ingest.skeleton import smpl_fk

        pos, _ = smpl_fk(poses[:, :3], poses[:, 3:], trans, self.skel)
        return pos



def ankles_anchor(body: SmplBody, ankles: dict[str, np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    """A :func:`pose_clip` anchor that keeps the midpoint of the two ankles at the midpoint of ``ankles``
    ("left"/"right" positions, m): the root offset per frame that plants both feet."""
    li, ri = body.idx("left_ankle"), body.idx("right_ankle")
    target = 0.5 * (ankles["left"] + ankles["right"])
    return lambda pos: target - 0.5 * (pos[:, li] + pos[:, ri])

def pose_clip(
    body: SmplBody,
    clip_id: str,
    fps: float,
    R: dict[str, np.ndarray],
    pelvis_target: np.ndarray,
    anchor: Callable[[np.ndarray], np.ndarray] | None,
    provenance: dict,
) -> SmplClip:
    """Globals + pelvis target → SmplClip; with ``anchor``, trans is corrected so the anchored joints
    stay where the anchor function says (feet planted exactly)."""
    T = len(pelvis_target)
    poses = body.poses_from_globals(R, T)
    trans = pelvis_target - body.J[0]  # pelvis_world = J0 + trans (SMPL)
    if anchor is not None:
        pos = body.fk(poses, trans)
        trans = trans + anchor(pos)
    return SmplClip(clip_id=clip_id, fps=fps, poses=poses, trans=trans, provenance=provenance)
