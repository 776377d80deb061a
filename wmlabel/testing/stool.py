"""A scripted perch on a high stool: the body rests on its pelvis with the feet off the ground.

Frames: the robot's world frame (Z-up, metres, ground z = 0), robot at the origin facing +x.
"""

from __future__ import annotations

import numpy as np

from wmlabel.motion import RobotMotion
from wmlabel.testing.scripted import _motion, _smoothstep, sit_motion


def _poses(profile, fps: float, hip_flex_rad: float, knee_rad: float, seated: bool):
    """(standing motion, joint names, standing pose, perched pose): the perch folds hips and knees of the standing
    pose (``seated``: of the end of the 0.25 m sit, trunk and arms included), ankles level."""
    base = sit_motion(profile, 0.25, fps)  # its standing pose, trunk and arms
    names = list(profile.joint_names)
    stand = base.dof_pos_rad[0]
    perch = (base.dof_pos_rad[-1] if seated else stand).copy()
    for side in ("left", "right"):
        perch[names.index(f"{side}_hip_pitch")] = -hip_flex_rad
        perch[names.index(f"{side}_knee")] = knee_rad
        perch[names.index(f"{side}_ankle_pitch")] = 0.0
    return base, names, stand, perch


def _stool_top(kin, mid: int) -> tuple[float, np.ndarray]:
    """(lowest point of the pelvis geom, pelvis origin) at frame ``mid`` of ``kin``."""
    smp = np.isin(kin.sample_geom, kin.geoms_of(["pelvis"]))
    low = float((kin.sample_pos_m[mid, smp, 2] - kin.sample_radius_m[smp]).min())
    return low, kin.body_pos_m[mid, kin.body_id("pelvis")]


def stool_motion(
    profile,
    seat_height_m: float = 0.60,
    fps: float = 50.0,
    *,
    hip_flex_rad: float = 1.3,
    knee_rad: float = 2.3,
    approach_m: float = 0.3,
    clip_id: str = "stool",
) -> RobotMotion:
    """Stand 1 s ``approach_m`` in front of a high stool, get onto it in 1 s (up first, then back over its top),
    perch 5 s, get down in 1 s.

    Perched, the hips are flexed by ``hip_flex_rad`` (less than a chair's right angle: the thighs slope down to
    the knees) and the knees by ``knee_rad`` (the shins hang back, the feet under the seat's front, well off the
    ground); the pelvis' lowest point rests at ``seat_height_m``. ``metadata["scripted"]["scene"]`` is the
    stool's top, a 5 cm slab under the pelvis (the legs hang around a stool's post, so no box down to the
    ground fits); ``perch_s`` is the perch's [start, end] in s."""
    from wmlabel.scene.infer.kinematics import forward_kinematics
    from wmlabel.scene.model import Box, Scene

    base, names, stand, perch = _poses(profile, fps, hip_flex_rad, knee_rad, seated=True)
    T = int(round(8.0 * fps))
    t = np.arange(T) / fps
    w = _smoothstep(t - 1.0) * (t < 7.0) + _smoothstep(8.0 - t) * (t >= 7.0)
    dof = stand[None] + w[:, None] * (perch - stand)[None]
    root = np.tile(base.root_pos_m[0], (T, 1))
    quat = np.tile(base.root_quat_wxyz[0], (T, 1))
    probe = forward_kinematics(_motion(profile, clip_id, fps, root, quat, dof, {}), profile)
    low, centre = _stool_top(probe, int(round(4.0 * fps)))
    root[:, 2] += np.clip(1.6 * w, 0.0, 1.0) * (seat_height_m - low)  # up first ...
    root[:, 0] += approach_m * (1.0 - w)  # ... then back over the top
    stool = Box("stool", [float(centre[0]), 0.0, seat_height_m - 0.025], [0.15, 0.15, 0.025], kind="chair")
    scene = Scene(name="stool", boxes=[stool])
    scripted = {"kind": "stool", "scene": scene.to_dict(), "perch_s": [2.0, 7.0]}
    return _motion(profile, clip_id, fps, root, quat, dof, scripted)


def edge_perch_motion(
    profile,
    fps: float = 50.0,
    *,
    approach_m: float = 0.12,
    sink_m: float = 0.04,
    hip_flex_rad: float = 1.0,
    knee_rad: float = 1.6,
    hand_pitch_rad: float = 0.3,
    clip_id: str = "edge_perch",
) -> RobotMotion:
    """A perch as real high-stool sits look once retargeted: the robot stands 1 s only ``approach_m`` in front of
    where it will rest, its pelvis' lowest point barely above the stool's top and its hip geoms already inside the
    stool; in 1 s it slides back over the edge at standing height while its hips and knees fold (the thighs sweep
    through the seat's front, the feet leave the ground), then sinks ``sink_m`` onto the top in 0.4 s; it perches
    2.6 s with the thighs sloping steeply down to the knees (``hip_flex_rad`` of hip flexion: their knee ends
    ≈ 0.17 m below the buttocks, the hip geoms ≈ 4 cm), the feet off the ground (on the rungs) and the right hand
    on the seat's edge beside the hip (shoulder pitched by ``hand_pitch_rad``, ≈ 3 cm below the top); it rises in
    0.4 s while sliding forward in 1 s, and stands 1 s.

    ``metadata["scripted"]``: ``scene`` (the stool's top, a 5 cm slab 0.3 × 0.3 m under the pelvis, whose height is
    the perched pelvis geom's lowest point), ``perch_s`` (the perch's [start, end] in s)."""
    from wmlabel.scene.infer.kinematics import forward_kinematics
    from wmlabel.scene.model import Box, Scene

    base, names, stand, perch = _poses(profile, fps, hip_flex_rad, knee_rad, seated=False)
    perch[names.index("right_shoulder_pitch")] = hand_pitch_rad
    perch[names.index("right_shoulder_roll")] = -0.3
    T = int(round(7.0 * fps))
    t = np.arange(T) / fps
    fold = _smoothstep(t - 1.0) * (t < 5.0) + _smoothstep(6.0 - t) * (t >= 5.0)  # slide back / forward
    sink = _smoothstep((t - 2.0) / 0.4) * (t < 5.0) + _smoothstep((5.4 - t) / 0.4) * (t >= 5.0)
    dof = stand[None] + fold[:, None] * (perch - stand)[None]
    root = np.tile(base.root_pos_m[0], (T, 1))
    quat = np.tile(base.root_quat_wxyz[0], (T, 1))
    root[:, 0] += approach_m * (1.0 - fold)
    root[:, 2] -= sink_m * sink
    kin = forward_kinematics(_motion(profile, clip_id, fps, root, quat, dof, {}), profile)
    top, centre = _stool_top(kin, int(round(4.0 * fps)))
    stool = Box("stool", [float(centre[0]), 0.0, top - 0.025], [0.15, 0.15, 0.025], kind="chair")
    scene = Scene(name="edge_perch", boxes=[stool])
    scripted = {"kind": "stool", "scene": scene.to_dict(), "perch_s": [2.4, 5.0]}
    return _motion(profile, clip_id, fps, root, quat, dof, scripted)
