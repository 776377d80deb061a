"""Rotations in the project's convention: quaternions are **wxyz** (MuJoCo's order).

scipy's :class:`~scipy.spatial.transform.Rotation` speaks xyzw; this module is the one place that
converts, so every other module works in wxyz only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def wxyz_to_xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz)
    return np.concatenate([q[..., 1:4], q[..., :1]], axis=-1)


def xyzw_to_wxyz(quat_xyzw: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_xyzw)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def rotation_from_wxyz(quat_wxyz: np.ndarray) -> Rotation:
    """A scipy Rotation from (..., 4) wxyz quaternions (flattened to a stack)."""
    q = np.asarray(quat_wxyz, dtype=np.float64).reshape(-1, 4)
    return Rotation.from_quat(wxyz_to_xyzw(q))


def rotation_to_wxyz(rot: Rotation) -> np.ndarray:
    return xyzw_to_wxyz(rot.as_quat())


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (rad) -> (..., 4) wxyz."""
    rv = np.asarray(rotvec, dtype=np.float64)
    out = rotation_to_wxyz(Rotation.from_rotvec(rv.reshape(-1, 3)))
    return out.reshape(rv.shape[:-1] + (4,))


def quat_to_rotvec(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return rotation_from_wxyz(q).as_rotvec().reshape(q.shape[:-1] + (3,))


def quat_from_matrix(mat: np.ndarray) -> np.ndarray:
    m = np.asarray(mat, dtype=np.float64)
    out = rotation_to_wxyz(Rotation.from_matrix(m.reshape(-1, 3, 3)))
    return out.reshape(m.shape[:-2] + (4,))


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return rotation_from_wxyz(q).as_matrix().reshape(q.shape[:-1] + (3, 3))


def quat_mul(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (apply b, then a), broadcasting over leading axes."""
    a = np.asarray(a_wxyz, dtype=np.float64)
    b = np.asarray(b_wxyz, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.array(q_wxyz, dtype=np.float64)
    q[..., 1:] *= -1.0
    return q


def quat_rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by quaternions q (..., 4)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_continuous(quat_wxyz: np.ndarray) -> np.ndarray:
    """Flip signs along time (axis 0) so consecutive quaternions lie in the same hemisphere."""
    q = np.array(quat_wxyz, dtype=np.float64)
    if len(q) < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return q


def quat_normalize(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def yaw_of(quat_wxyz: np.ndarray) -> np.ndarray:
    """Heading (rad) about world +z of the body x axis."""
    x_axis = quat_rotate(quat_wxyz, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(x_axis[..., 1], x_axis[..., 0])


def slerp_wxyz(times_s: np.ndarray, quat_wxyz: np.ndarray, new_times_s: np.ndarray) -> np.ndarray:
    """Spherical interpolation of a (T, 4) wxyz track onto new times (clamped to the track's span)."""
    t = np.asarray(times_s, dtype=np.float64)
    nt = np.clip(np.asarray(new_times_s, dtype=np.float64), t[0], t[-1])
    if len(t) == 1:
        return np.repeat(np.asarray(quat_wxyz, dtype=np.float64)[:1], len(nt), axis=0)
    s = Slerp(t, rotation_from_wxyz(quat_wxyz))
    return quat_continuous(rotation_to_wxyz(s(nt)))


def matrix_about(axis: str, angle_rad) -> np.ndarray:
    """Right-handed rotation matrices (..., 3, 3) about the frame's ``axis`` ("x", "y" or "z") by ``angle_rad``
    (a number or an array of angles, rad): ``matrix_about("z", a) @ [1, 0, 0] = [cos a, sin a, 0]``."""
    if axis not in ("x", "y", "z"):
        raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")
    a = np.asarray(angle_rad, dtype=np.float64)
    return Rotation.from_euler(axis, a.reshape(-1, 1)).as_matrix().reshape(a.shape + (3, 3))


def quat_about(axis: str, angle_rad) -> np.ndarray:
    """wxyz quaternions (..., 4) of :func:`matrix_about`'s rotations."""
    a = np.asarray(angle_rad, dtype=np.float64)
    return rotation_to_wxyz(Rotation.from_euler(axis, a.reshape(-1, 1))).reshape(a.shape + (4,))


def quat_canonical(quat_wxyz: np.ndarray) -> np.ndarray:
    """The same rotations with w >= 0 (the hemisphere MuJoCo's ``mju_mat2Quat`` returns)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return np.where(q[..., :1] < 0.0, -q, q)


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (rad) -> (..., 3, 3) rotation matrices."""
    rv = np.asarray(rotvec, dtype=np.float64)
    return Rotation.from_rotvec(rv.reshape(-1, 3)).as_matrix().reshape(rv.shape[:-1] + (3, 3))


def matrix_from_euler_intrinsic(axes: str, angles_rad: np.ndarray) -> np.ndarray:
    """(T, 3, 3) = R_axes[0](a0) · R_axes[1](a1) · ... (intrinsic rotations in the listed order, as BVH
    channels are applied). ``axes``: upper-case letters from "XYZ"; ``angles_rad``: (T, len(axes))."""
    a = np.asarray(angles_rad, dtype=np.float64).reshape(-1, len(axes))
    return Rotation.from_euler(axes.upper(), a).as_matrix()


def smooth_matrices(mat: np.ndarray, sigma_frames: float) -> np.ndarray:
    """(T, 3, 3) rotation track low-passed along time: the sign-continuous quaternions are Gaussian-filtered
    (``sigma_frames``) and renormalised, i.e. each frame becomes the weighted chordal mean of its
    neighbours (exact for the mean of rotations that lie in one hemisphere, as neighbours in time do)."""
    from scipy.ndimage import gaussian_filter1d

    m = np.asarray(mat, dtype=np.float64).reshape(-1, 3, 3)
    if sigma_frames <= 0 or len(m) < 3:
        return m.copy()
    q = quat_continuous(quat_from_matrix(m))
    return quat_to_matrix(quat_normalize(gaussian_filter1d(q, sigma_frames, axis=0, mode="nearest")))


def rate_limit_matrices(mat: np.ndarray, max_step_rad: float) -> np.ndarray:
    """(T, 3, 3) rotation track whose frame-to-frame rotation angle never exceeds ``max_step_rad``: each
    frame moves from the previous output toward its input rotation by at most that angle (a geodesic
    step on SO(3)). Only the stretches where the input turns faster are walked frame by frame."""
    m = np.asarray(mat, dtype=np.float64).reshape(-1, 3, 3)
    q = quat_continuous(quat_from_matrix(m))
    step = 2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=-1)), 0.0, 1.0))
    if len(q) < 2 or step.max() <= max_step_rad:
        return m.copy()
    out = q.copy()
    t = int(np.argmax(step > max_step_rad)) + 1
    while t < len(q):
        p, target = out[t - 1], q[t]
        c = float(p @ target)  # the scalar part of p⁻¹ ⊗ target: cos of half the angle between them
        if c < 0.0:
            target, c = -target, -c
        half = float(np.arccos(min(1.0, c)))
        if 2.0 * half <= max_step_rad:
            out[t] = q[t]
            later = np.flatnonzero(step[t:] > max_step_rad)  # caught up: jump to the next fast stretch
            if not len(later):
                break
            t += int(later[0]) + 1
            continue
        # the geodesic step of max_step_rad from p toward the target: p ⊗ exp(f · log(p⁻¹ ⊗ target)), f the
        # step's fraction of the angle, written as the slerp from p to the target at f
        f = max_step_rad / (2.0 * half)
        out[t] = (np.sin((1.0 - f) * half) * p + np.sin(f * half) * target) / np.sin(half)
        t += 1
    return quat_to_matrix(out)


def frame_from_left_up(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation with z = up, y = left (orthogonalised against up), x = y × z (forward)."""
    up, left = np.asarray(up, dtype=np.float64), np.asarray(left, dtype=np.float64)
    z = up / np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)
    y = left - z * np.sum(left * z, axis=-1, keepdims=True)
    y = y / np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-9)
    return np.stack([np.cross(y, z), y, z], axis=-1)


def swing_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotation turning direction ``a`` onto direction ``b`` (about a × b); for
    opposite directions a half turn about an axis perpendicular to ``a``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    c = np.sum(a * b, axis=-1, keepdims=True)
    ortho = np.cross(a, np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
    ortho = ortho / np.maximum(np.linalg.norm(ortho, axis=-1, keepdims=True), 1e-12)
    unit = np.where(s > 1e-9, axis / np.maximum(s, 1e-12), ortho)
    return matrix_from_rotvec(unit * np.arctan2(s, c))
