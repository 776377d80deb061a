"""Built-in demo motions: synthetic human motions in SMPL parameters for the paper's three tasks.

* ``sit``  — stand, sit down onto a chair (parameter ``seat_height_m``), stay seated;
* ``lie``  — sit on a bed's edge, then lie back onto its raised back (parameter ``incline_deg``);
* ``lean`` — shift the weight onto the left foot, lift the free right foot (parameter ``raise_m``),
  then lean on a wall on the left by the elbow or the shoulder (``contact``).

Real sitting/lying/leaning recordings with scene geometry are not freely redistributable, so the
project makes its own. Each clip is written as an AMASS-style ``.npz`` (``poses`` (T, 72) axis-angle,
``trans`` (T, 3), ``betas``, ``gender``, ``mocap_framerate``; Z-up world) so it goes through the real
ingest → retarget → smooth → annotate path; a ``provenance`` entry marks it ``synthetic``.

Frames and scenes. The human faces world +x with the left side at +y and starts with the pelvis
above the origin, as the robot does. The scenes are the **robot-frame** presets of the paper's
conditions (the conditions are robot conditions: a 0.25 m chair is 0.25 m for the G1), and the human
motion is designed through the retarget's default scale factors (root x/y 0.80, root z 0.84, limb
bones 0.80: ``wmlabel/retarget/g1_23dof.toml``) so that the *retargeted* G1 puts its pelvis on the
seat, its back on the bed and its elbow on the wall. The human is not drawn to a human-sized scene.

Physical sense: the support foot's ankle is pinned in the world (``trans`` is solved per frame so
it does not move) and the foot is kept flat until it lifts, so there is no skating and no ground
penetration; all timing is smoothstep-blended (continuous velocity), and the clip starts and ends
at rest. After retarget and smoothing the G1 rests *on* its scene and not in it (checked by
``tests/test_demo.py`` with MuJoCo's collision distances: no geom deeper than 2 cm in any box):

* sit — the pelvis sphere pressed ``SEAT_PRESS_M`` into the seat;
* lie — the G1's pelvis and torso end reclined by 90° − incline (a few degrees more where the back rest
  is otherwise out of reach: 48.75° on the 45° bed), so the back lies *along* the back rest (flat on a
  0° bed, upright against a 90° one), pressed ``BACK_PRESS_M`` into it; the pose is solved on
  the G1's own collision spheres/capsules (:func:`wmlabel.demo.g1_trunk.lie_pose`), and the human pitches subtract
  the lean
  of the retarget's keypoint frames in the SMPL rest pose (:func:`wmlabel.demo.lie.rest_recline`: pelvis → spine1 leans
  back ≈ 14°, spine3 → neck ≈ 11°, which the retarget passes on to the G1's pelvis and torso);
* lean — the body rolls about the support ankle only until the arm is at the wall face (1 cm press), and
  the wall stands where that arm ends (``LEAN_WALL_DISTANCE_M``); the roll (``LEAN_ROLL_RAD``) is sized so
  that the arm comes within the contact distance just before the CoM leaves the support foot.

Modules: ``design`` (the G1 and retarget figures the design aims through), ``body`` (the SMPL skeleton, timing,
clips from global rotations), ``limbs`` (legs, trunk, arms), ``g1_trunk`` (the G1's trunk geoms, the lying pose),
``sit`` / ``lie`` / ``lean`` (the three generators), ``tasks`` (parameters, :func:`generate`), ``clip`` (files).
"""

from wmlabel.demo.clip import SmplClip, npz_bytes, write_clip
from wmlabel.demo.design import (
    BACK_PRESS_M,
    DEFAULT_FPS,
    G1_FOOT_Y_M,
    G1_PELVIS_SPHERE_OFFSET_M,
    G1_PELVIS_SPHERE_RADIUS_M,
    LIMB_SCALE,
    ROOT_XY_SCALE,
    ROOT_Z_SCALE,
    SEAT_FRONT_X_M,
    SEAT_PRESS_M,
    SIT_DEPTH_M,
)
from wmlabel.demo.lean import LEAN_ARM_S, LEAN_ROLL_RAD, LEAN_WALL_DISTANCE_M, make_lean
from wmlabel.demo.lie import make_lie
from wmlabel.demo.sit import make_sit
from wmlabel.demo.tasks import DEFAULT_CLIPS, TASKS, Task, generate, write_demo_inputs

__all__ = [
    "BACK_PRESS_M",
    "DEFAULT_CLIPS",
    "DEFAULT_FPS",
    "G1_FOOT_Y_M",
    "G1_PELVIS_SPHERE_OFFSET_M",
    "G1_PELVIS_SPHERE_RADIUS_M",
    "LEAN_ARM_S",
    "LEAN_ROLL_RAD",
    "LEAN_WALL_DISTANCE_M",
    "LIMB_SCALE",
    "ROOT_XY_SCALE",
    "ROOT_Z_SCALE",
    "SEAT_FRONT_X_M",
    "SEAT_PRESS_M",
    "SIT_DEPTH_M",
    "SmplClip",
    "TASKS",
    "Task",
    "generate",
    "make_lean",
    "make_lie",
    "make_sit",
    "npz_bytes",
    "write_clip",
    "write_demo_inputs",
]
