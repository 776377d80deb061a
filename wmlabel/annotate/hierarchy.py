"""The limb-node hierarchy: ParentPath(c) and the active set A(t).

The paper: A(t) = {c_waist} ∪ ⋃_{c ∈ C(t)} ParentPath(c), W(t) = {1..K} \\ A(t), where ParentPath(c)
is every joint on the kinematic-tree path between the body in contact and the waist joint.
"""

from __future__ import annotations

import numpy as np


def parent_path(profile, body: str) -> list[str]:
    """ParentPath(c) for a contact on ``body``: the joints on the tree path from the joint that moves
    ``body`` to the waist joint, both included. A contact on the root body (pelvis) adds nothing.

    Examples (G1): left foot → left ankle roll … left hip pitch, waist_yaw; left elbow → left elbow,
    shoulder yaw/roll/pitch, waist pitch, waist roll, waist_yaw; torso → waist pitch, roll, yaw."""
    joint = profile.joint_of_body(body)
    if joint is None:
        return []
    return profile.tree_path(joint, profile.waist_joint)


def default_root_contact_bodies(profile) -> tuple[str, ...]:
    """Bodies whose contacts count like the root's: those moved by a hip joint (G1: hip roll link
    with the hip capsule, hip yaw link with the thigh). Sitting puts them on the seat with the pelvis."""
    out = []
    for name in profile.body_names:
        j = profile.joint_of_body(name)
        if j is not None and "hip" in j:
            out.append(name)
    return tuple(out)


def body_joint_masks(profile, body_names: list[str], root_contact_bodies=()) -> np.ndarray:
    """(B, K) bool: row b marks ParentPath(body_names[b]) in profile joint order; rows of
    ``root_contact_bodies`` are empty, like the root body's."""
    index = {j: i for i, j in enumerate(profile.joint_names)}
    masks = np.zeros((len(body_names), profile.num_dof), dtype=bool)
    rooted = set(root_contact_bodies)
    for b, name in enumerate(body_names):
        if not name or name in rooted:
            continue
        for j in parent_path(profile, name):
            masks[b, index[j]] = True
    return masks


def active_joints(supporting: np.ndarray, masks: np.ndarray, waist_index: int) -> np.ndarray:
    """A(t) as a (T, K) bool array: the waist joint plus ParentPath of each supporting body.

    ``supporting`` is (T, B) bool over the same bodies as ``masks`` (B, K)."""
    active = (supporting.astype(np.float32) @ masks.astype(np.float32)) > 0.5
    active[:, waist_index] = True
    return active
