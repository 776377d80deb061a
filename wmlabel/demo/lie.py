"""The ``lie`` demo: sit on a bed's edge, then lie back onto its back rest at a given incline."""

from __future__ import annotations

import math

import numpy as np

from wmlabel import rotations as rot
from wmlabel.demo.body import SmplBody, ankles_anchor, pose_clip, ramp, time_grid
from wmlabel.demo.clip import provenance
from wmlabel.demo.design import (
    DEFAULT_FPS,
    G1_PELVIS_SPHERE_OFFSET_M,
    G1_PELVIS_SPHERE_RADIUS_M,
    LIE_HINGE_GAP_M,
    LIE_MAX_SIT_DEPTH_M,
    ROOT_XY_SCALE,
    ROOT_Z_SCALE,
    SEAT_FRONT_X_M,
    SEAT_PRESS_M,
)
from wmlabel.demo.g1_trunk import lie_pose, trunk_clearance
from wmlabel.demo.limbs import arms_on_belly, leg_chain, rest_ankles, sit_down, spread_trunk


def make_lie(incline_deg: float = 45.0, duration_s: float = 8.0, fps: float = DEFAULT_FPS, clip_id: str | None = None):
    """Sit on the bed's edge (1–3.2 s), hold, then lie back onto the back rest at ``incline_deg``.

    The G1 ends with pelvis and torso both reclined by about 90° − incline (from vertical), so its back
    lies along the back rest (flat on a 0° bed, upright against a 90° one), the pelvis sphere pressed
    into the seat and the trunk pressed ``BACK_PRESS_M`` into the back rest (:func:`lie_pose`)."""
    from wmlabel.scene import preset

    params = {"incline_deg": incline_deg, "duration_s": duration_s, "fps": fps}
    scene = preset("bed", incline_deg=incline_deg, front_x_m=SEAT_FRONT_X_M)
    seat = scene.box("bed_seat")
    front_x = seat.center_m[0] + seat.half_size_m[0]
    hinge_x = seat.center_m[0] - seat.half_size_m[0]
    h = seat.top_height_m()
    body = SmplBody()
    t = time_grid(duration_s, fps)
    T = len(t)
    theta = math.radians(incline_deg)
    off_p = rest_recline(body, "pelvis", "spine1")
    off_t = rest_recline(body, "spine3", "neck")
    final, alpha = lie_pose(theta, hinge_x, front_x, h)  # final G1 root and pelvis/torso recline
    # deep on the seat, the pelvis close to the back rest's hinge, as one sits before lying back; an
    # upright back rest that the seated trunk reaches (legs still clear of the seat's front edge) is
    # leant on from the start instead: lying back against it then slides nothing under the thighs
    upright_x = float(lie_pose(theta, hinge_x, front_x, h, upright=True)[0][0])
    sx = hinge_x + G1_PELVIS_SPHERE_RADIUS_M + LIE_HINGE_GAP_M
    if upright_x >= front_x - LIE_MAX_SIT_DEPTH_M:
        sx = min(sx, upright_x)
    sz = h + G1_PELVIS_SPHERE_RADIUS_M - SEAT_PRESS_M
    t_sit, t_hold, t_lie0, t_lie1 = 3.2, 3.8, 4.2, 6.4
    lie = ramp(t, t_lie0, t_lie1)
    # seated upright *for the G1* (its torso follows spine3 → neck, which leans back off_t at rest):
    # a reclined seated torso would already touch an upright back rest before lying back
    sit_pelvis, p_pitch_sit, t_pitch_sit = sit_down(
        body, t, 1.0, t_sit, sx, sz + G1_PELVIS_SPHERE_OFFSET_M, seated_pitch=off_t
    )
    # human global pitches (about +y, forward positive) blending from the seated pose into the ones
    # the retarget turns into a G1 pelvis and torso reclined by alpha (keypoint-frame offsets removed)
    p_pelvis = (1 - lie) * p_pitch_sit + lie * (off_p - alpha)
    p_spine3 = (1 - lie) * (p_pitch_sit + t_pitch_sit) + lie * (off_t - alpha)
    recline = off_p - p_pelvis  # the G1 pelvis recline per frame
    # G1 root path while lying back: the pelvis rolls on the seat (its sphere stays pressed in) and
    # slides from the seated spot to where the back meets the back rest
    up = np.array([0.0, 0.0, 1.0])
    seat_p0 = np.array([0.0, 0.0, h])
    root = np.zeros((T, 3))
    for k in range(T):
        r = np.array([sx + lie[k] * (final[0] - sx), 0.0, h])
        r[2] += -SEAT_PRESS_M - trunk_clearance(r, recline[k], up, seat_p0, "pelvis")
        root[k] = r
    root[:, 2] += lie * (final[2] - root[-1, 2])  # a flat back rest may lift the final pose off the seat
    lie_pelvis = root / np.array([ROOT_XY_SCALE, ROOT_XY_SCALE, ROOT_Z_SCALE])
    w = ramp(t, t_hold, t_lie0)  # both paths are still here: hand over from the sit-down's
    pelvis = (1 - w)[:, None] * sit_pelvis + w[:, None] * lie_pelvis
    R: dict[str, np.ndarray] = {}
    R_pelvis = rot.matrix_about("y", p_pelvis)
    R["pelvis"] = R_pelvis
    spread_trunk(R, R_pelvis, p_spine3 - p_pelvis)
    ankles = rest_ankles(body)
    for side in ("left", "right"):
        a = np.broadcast_to(ankles[side], (T, 3)).copy()
        leg_chain(body, side, pelvis, R_pelvis, a, R)
    arms_on_belly(
        R, R["spine3"], ramp(t, t_lie0 - 0.6, t_lie0 + 0.6), 0.25 * ramp(t, 1.0, 2.0), 0.3 + 1.0 * ramp(t, 1.0, 2.5)
    )
    for side in ("left", "right"):
        R[f"{side}_collar"] = R["spine3"]
    clip = pose_clip(
        body,
        clip_id or f"demo_lie_{int(round(incline_deg)):02d}deg",
        fps,
        R,
        pelvis,
        ankles_anchor(body, ankles),
        provenance("lie", params),
    )
    return clip, scene


def rest_recline(body: SmplBody, base: str, top: str) -> float:
    """Recline (rad, backwards positive) of the retarget's keypoint frame ``base → top`` in the SMPL rest
    pose. The retarget orients the G1's pelvis by pelvis → spine1 and its torso by spine3 → neck
    (``wmlabel/retarget/targets.py``); in the rest skeleton both lean back (≈ 14° and 11°), so an
    upright human segment gives a reclined G1 segment and the design must subtract this."""
    v = body.J[body.idx(top)] - body.J[body.idx(base)]
    return math.atan2(-v[0], v[2])
