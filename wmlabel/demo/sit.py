"""The ``sit`` demo: stand, sit down onto a chair of a given seat height (robot frame), stay seated."""

from __future__ import annotations

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.body import SmplBody, ankles_anchor, pose_clip, ramp, time_grid
from wmlabel.demo.clip import provenance
from wmlabel.demo.design import (
    DEFAULT_FPS,
    G1_PELVIS_SPHERE_OFFSET_M,
    G1_PELVIS_SPHERE_RADIUS_M,
    SEAT_FRONT_X_M,
    SEAT_PRESS_M,
    SIT_DEPTH_M,
)
from wmlabel.demo.limbs import arms_relaxed, leg_chain, rest_ankles, sit_down, spread_trunk


def make_sit(
    seat_height_m: float = 0.25, duration_s: float = 6.0, fps: float = DEFAULT_FPS, clip_id: str | None = None
):
    """Stand 1 s, sit down onto a chair of ``seat_height_m`` (robot frame) over 2.2 s, stay seated."""
    from wmlabel.scene import preset

    params = {"seat_height_m": seat_height_m, "duration_s": duration_s, "fps": fps}
    scene = preset("chair", seat_height_m=seat_height_m, front_x_m=SEAT_FRONT_X_M)
    seat = scene.box("seat")
    front_x = seat.center_m[0] + seat.half_size_m[0]
    body = SmplBody()
    t = time_grid(duration_s, fps)
    T = len(t)
    # robot pelvis on the seat: sphere centre just behind the front edge, pressed SEAT_PRESS_M in
    # well back on the seat, so that once the trunk is upright the CoM sits over the pelvis contact
    # and the feet carry little load (the load rule then frees the legs)
    sphere_x = front_x - G1_PELVIS_SPHERE_RADIUS_M - SIT_DEPTH_M
    target_x = sphere_x
    target_z = seat_height_m + G1_PELVIS_SPHERE_RADIUS_M - SEAT_PRESS_M + G1_PELVIS_SPHERE_OFFSET_M
    pelvis, p_pitch, t_pitch = sit_down(body, t, 1.0, 3.2, target_x, target_z, seated_pitch=-0.20)
    R: dict[str, np.ndarray] = {}
    R_pelvis = rot.matrix_about("y", p_pitch)
    R["pelvis"] = R_pelvis
    spread_trunk(R, R_pelvis, t_pitch - 0.15 * ramp(t, 3.0, 3.8))
    ankles = rest_ankles(body)
    for side in ("left", "right"):
        leg_chain(body, side, pelvis, R_pelvis, np.broadcast_to(ankles[side], (T, 3)), R)
    # hands come forward onto the thighs as the body goes down (not onto the seat beside the pelvis)
    arms_relaxed(R, T, R["spine3"], forward_rad=0.25 * ramp(t, 1.0, 2.0), elbow_rad=0.3 + 1.0 * ramp(t, 1.0, 2.5))
    clip = pose_clip(
        body,
        clip_id or f"demo_sit_{int(round(seat_height_m * 100)):03d}cm",
        fps,
        R,
        pelvis,
        ankles_anchor(body, ankles),
        provenance("sit", params),
    )
    return clip, scene
