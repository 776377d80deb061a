"""Scene inference: fit supporting boxes (seat, inclined back surface, wall) to where a robot motion rests.

Most human motion (AMASS and the like) comes without chair, bed or wall geometry. Supports leave a
trace in the motion itself: a non-foot body that stays still, above the ground, while the body could
not hold itself up on its feet, is resting on something. This module turns such rests into boxes:

- **seat** — a horizontal top under a resting pelvis / hips / thighs, at the lowest point of their
  collision geoms (sphere or capsule surface, not the body origin), or, when the feet are off the ground
  (a perch on a high stool), at the lowest point of the pelvis geom (the buttocks); the box stands on the
  ground, or is its top slab when the legs pass under it.
- **back** — an inclined slab under a resting, reclined trunk: the plane tangent to the torso
  capsule's back side (orientation from the capsule's axis and the trunk's lateral axis).
- **wall** — a vertical slab beside a resting shoulder / elbow / hand: the plane tangent to the geom
  on the side away from the body centre.

Every box carries ``evidence`` {role, body, geoms, start_s, duration_s, residual_m, confidence, ...};
candidates below ``InferConfig.confidence_threshold`` are returned in the report and not used.
:func:`infer_scene` is pure (no files); ``wmlabel.scene.resolve.resolve_scene`` maps a ``--scene`` spec to a scene.

Modules, one job each: ``config`` (settings), ``kinematics`` (the clip's geoms over time), ``rest`` (rest
detection), ``support`` (support need), ``rect`` (planes, footprints, boxes), ``candidate`` (evidence and
confidence), ``seat`` / ``back`` / ``wall`` (the three fitters), ``scene`` (the inference).

Frames: the robot's world frame (Z-up, metres, ground z = 0), where the robot motion lives; the
scene it returns has ``frame = "robot"``. Thresholds and their readings: ``docs/scene_inference.md``.
"""

from __future__ import annotations

from wmlabel.scene.infer.back import fit_back
from wmlabel.scene.infer.config import INFER_SPEC, InferConfig
from wmlabel.scene.infer.kinematics import Kinematics, forward_kinematics
from wmlabel.scene.infer.rest import body_rest_intervals, rest_intervals, smoothed_speed
from wmlabel.scene.infer.scene import infer_scene
from wmlabel.scene.infer.seat import fit_seat
from wmlabel.scene.infer.support import support_need
from wmlabel.scene.infer.wall import fit_wall

__all__ = [
    "INFER_SPEC",
    "InferConfig",
    "Kinematics",
    "body_rest_intervals",
    "fit_back",
    "fit_seat",
    "fit_wall",
    "forward_kinematics",
    "infer_scene",
    "rest_intervals",
    "smoothed_speed",
    "support_need",
]
