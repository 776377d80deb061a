"""Settings of scene inference (:class:`InferConfig`) and the ``--scene`` value that asks for it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from wmlabel.configio import config_from_dict, config_to_dict
from wmlabel.errors import InputError

INFER_SPEC = "infer"


@dataclass
class InferConfig:
    """Thresholds of scene inference. Lengths in metres, speeds in m/s, durations in seconds.

    Rest detection
    - ``rest_speed_threshold_m_s``: a body rests while the speed of its origin (positions smoothed
      over ``smooth_window_s``) stays below this.
    - ``min_rest_duration_s``: shortest rest that counts; ``max_rest_gap_s``: shorter gaps inside a
      rest are bridged (jitter).
    Geometry
    - ``min_height_above_ground_m``: a support surface lower than this is the ground itself.
    - ``contact_tolerance_m``: other resting geoms whose surface is this close to a fitted plane
      touch it too (they join the box's evidence and footprint).
    - ``penetration_tolerance_m``: robot geoms may sink this far into a box; deeper, at any frame
      of the clip, means the box cannot be there (the footprint is trimmed or the candidate dropped).
    - ``clearance_m``: gap kept between a trimmed box edge and the geom that trimmed it.
    - ``seat_margin_m`` / ``back_margin_m`` / ``wall_margin_m``: how far a box reaches past its
      contact points (before trimming); ``max_*_size_m`` cap the box's extent.
    - ``min_box_size_m``: a footprint narrower than this after trimming is no support (e.g. the gap
      between a standing robot's legs under its pelvis).
    - ``back_thickness_m`` / ``wall_thickness_m``: slab thickness behind the fitted plane.
    - ``seat_slab_thickness_m``: a seat whose box down to the ground cannot be placed (the body's own legs
      pass under its top in some frame: feet hanging under a high stool or on its rung, legs under a
      table) is fitted as its top slab of this thickness, which is what the body rests on (0: never).
    - ``perch_reach_m``: when no seat fits under the lowest seat points and the body rests with its feet off
      the ground (a perch on a high stool), the seat's top is set by the anchor's (buttocks') lowest point, and
      while the anchor is within this horizontal distance of where it rests (getting on, perching, getting
      off), the seat and contact bodies' own geoms in the seat (hips and thighs sliding over its edge, a hand
      gripping it) are its contact, not a conflict (about a step; 0: no perch seat).
    - ``min_back_tilt_deg``: a trunk must recline at least this far from vertical to be resting on a
      back surface (an upright trunk holds itself); beds steeper than 90 - this are not inferred.
    - ``wall_snap_deg``: a wall normal within this angle of the trunk's forward or lateral axis is
      snapped to it (people meet walls square to the trunk).
    Support and confidence
    - ``foot_ground_tolerance_m``: a sole geom this close to the ground stands on it.
    - ``support_margin_m``: the CoM must be at least this far outside the known support polygon
      (feet on the ground, plus supports already accepted) for a rest to *need* a support.
    - ``full_confidence_duration_s``: rests this long get the full duration score.
    - ``residual_scale_m``: fit residual at which the fit score is 0.5.
    - ``confidence_threshold``: candidates below it are reported, not used.
    Bodies (profile names; defaults are the G1's)
    - ``seat_bodies``: bodies that sit (first = anchor whose rest defines the interval);
      ``seat_contact_bodies``: bodies that may rest on a seat beside them (hands), never its height;
      ``back_bodies``: trunk bodies (first = anchor, must have a capsule); ``wall_bodies``: arm
      bodies that lean; ``centre_body``: the body centre that walls are away from.
    """

    rest_speed_threshold_m_s: float = 0.05
    min_rest_duration_s: float = 0.4
    max_rest_gap_s: float = 0.1
    smooth_window_s: float = 0.1
    min_height_above_ground_m: float = 0.08
    contact_tolerance_m: float = 0.03
    penetration_tolerance_m: float = 0.015
    clearance_m: float = 0.01
    seat_margin_m: float = 0.10
    back_margin_m: float = 0.10
    wall_margin_m: float = 0.30
    max_seat_size_m: float = 0.8
    max_back_size_m: float = 2.0
    max_wall_size_m: float = 2.0
    min_box_size_m: float = 0.10
    back_thickness_m: float = 0.08
    wall_thickness_m: float = 0.10
    seat_slab_thickness_m: float = 0.05
    perch_reach_m: float = 0.4
    min_back_tilt_deg: float = 20.0
    wall_snap_deg: float = 25.0
    foot_ground_tolerance_m: float = 0.03
    support_margin_m: float = 0.0
    full_confidence_duration_s: float = 1.0
    residual_scale_m: float = 0.02
    confidence_threshold: float = 0.5
    seat_bodies: tuple[str, ...] = (
        "pelvis",
        "left_hip_roll_link",
        "right_hip_roll_link",
        "left_hip_yaw_link",
        "right_hip_yaw_link",
    )
    seat_contact_bodies: tuple[str, ...] = (
        "left_wrist_pitch_link",
        "left_wrist_yaw_link",
        "right_wrist_pitch_link",
        "right_wrist_yaw_link",
    )
    back_bodies: tuple[str, ...] = ("torso_link",)
    wall_bodies: tuple[str, ...] = (
        "left_shoulder_yaw_link",
        "left_elbow_link",
        "left_wrist_pitch_link",
        "left_wrist_yaw_link",
        "right_shoulder_yaw_link",
        "right_elbow_link",
        "right_wrist_pitch_link",
        "right_wrist_yaw_link",
    )
    centre_body: str = "torso_link"

    def __post_init__(self) -> None:
        for name in ("seat_bodies", "seat_contact_bodies", "back_bodies", "wall_bodies"):
            setattr(self, name, tuple(getattr(self, name)))
        for f in self.__dataclass_fields__:
            v = getattr(self, f)
            if isinstance(v, float) and not (math.isfinite(v) and v >= 0):
                raise InputError(f"scene inference: {f} must be a finite number >= 0, got {v}")
        if self.rest_speed_threshold_m_s <= 0 or self.min_rest_duration_s <= 0:
            raise InputError("scene inference: rest_speed_threshold_m_s and min_rest_duration_s must be positive")
        if not 0.0 <= self.confidence_threshold <= 1.0:
            raise InputError(
                f"scene inference: confidence_threshold must be in [0, 1], got {self.confidence_threshold}"
            )
        if not 0.0 <= self.min_back_tilt_deg < 90.0:
            raise InputError(f"scene inference: min_back_tilt_deg must be in [0, 90), got {self.min_back_tilt_deg}")

    def to_dict(self) -> dict:
        """The settings as plain data (body tuples as lists), as stored in an inferred scene's source."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict, path: str | Path | None = None) -> InferConfig:
        """Settings from a table; an unknown key is an :class:`InputError` naming ``path`` and the key."""
        return config_from_dict(cls, d, path=path, where="scene inference")
