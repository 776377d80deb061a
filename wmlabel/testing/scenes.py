"""Comparisons for tests of scene inference: how far two labellings agree, the support faces of a box.

Frames: the scene's frame (robot world, Z-up, metres).
"""

from __future__ import annotations

import numpy as np

from wmlabel.errors import InputError
from wmlabel.scene.model import Box


def label_agreement(reference, other) -> dict:
    """How far two labellings of the same clip agree: ``interval`` = fraction of frames with the
    same weightless-interval flag, ``joints`` = fraction of (frame, joint) pairs with the same
    active/weightless state, ``contacts`` = fraction of frames with the same set of contact bodies."""
    if reference.num_frames != other.num_frames:
        raise InputError(f"labels have {reference.num_frames} and {other.num_frames} frames: not the same clip")
    same_i = np.asarray(reference.weightless_interval) == np.asarray(other.weightless_interval)
    same_j = np.asarray(reference.joint_active) == np.asarray(other.joint_active)
    same_c = [set(a) == set(b) for a, b in zip(reference.contact_bodies, other.contact_bodies)]
    return {"interval": float(np.mean(same_i)), "joints": float(np.mean(same_j)), "contacts": float(np.mean(same_c))}


def box_plane(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """(point on the top face, unit normal of the top face) of a box, in the scene frame. The top
    face is the box's local +z face (so for the presets and for inferred boxes); use
    :func:`wall_face` for walls."""
    n = box.rotation_matrix()[:, 2]
    return np.asarray(box.center_m) + n * box.half_size_m[2], n


def wall_face(box: Box, toward_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit normal) of the box's vertical face that faces the point ``toward_m``."""
    R = box.rotation_matrix()
    c = np.asarray(box.center_m)
    best = None
    for k in range(3):
        for sgn in (1.0, -1.0):
            n = sgn * R[:, k]
            if abs(n[2]) > 0.5:
                continue
            p = c + n * box.half_size_m[k]
            score = float(n @ (np.asarray(toward_m) - p))
            if best is None or score > best[0]:
                best = (score, p, n)
    return best[1], best[2]
