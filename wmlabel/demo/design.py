"""The figures the demo design aims through: the retarget's human → G1 scale factors and the G1's geometry.

The demo motions are human motions designed so that the *retargeted* G1 rests on its scene; these constants are
what that design assumes of the retarget (``wmlabel/retarget/g1_23dof.toml``) and of the G1 model
(``wmlabel/robots/g1/g1.xml``). Lengths in metres, robot frame.
"""

from __future__ import annotations

import numpy as np

#: the retarget's default human → G1 scale factors this design aims through (g1_23dof.toml)
ROOT_XY_SCALE = 0.80
ROOT_Z_SCALE = 0.84
LIMB_SCALE = 0.80
#: G1 geometry the design aims at (wmlabel/robots/g1/g1.xml): pelvis collision sphere below the root
G1_PELVIS_SPHERE_OFFSET_M = 0.08
G1_PELVIS_SPHERE_RADIUS_M = 0.07
#: how far (m) the design presses the G1's pelvis sphere into the seat, so the contact survives IK
#: error and smoothing (annotate counts contacts within 2 cm, penetration included)
SEAT_PRESS_M = 0.015
#: front edge of the chair and bed presets (m, robot frame): the standing G1's heels and shins are
#: clear of it (its heel is about 0.11 m behind the pelvis), as a person stands in front of a chair
SEAT_FRONT_X_M = -0.15
#: how far behind the seat's front edge (m) the seated G1's pelvis sphere ends up
SIT_DEPTH_M = 0.08

DEFAULT_FPS = 60.0
SMPL_WORLD = np.array(
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
)  # SMPL axes (x left, y up, z fwd) → world (facing +x)

#: lateral position (m) of the standing G1's left sole centre (right: mirrored)
G1_FOOT_Y_M = 0.12
#: gap (m) between the seated G1's pelvis sphere and the bed's back-rest hinge before lying back
LIE_HINGE_GAP_M = 0.06
#: deepest seated root position behind the bed's front edge (m) at which the G1's shins, feet planted,
#: still clear the edge
LIE_MAX_SIT_DEPTH_M = 0.29
#: the lying G1's root stays at least this far (m) in front of the bed's hinge when it slides back:
#: the pelvis sphere (radius G1_PELVIS_SPHERE_RADIUS_M) stays mostly over the seat
LIE_MIN_HINGE_CLEARANCE_M = 0.02
#: how far (m) the design presses the G1's back into the back rest (as SEAT_PRESS_M for the seat)
BACK_PRESS_M = 0.005
