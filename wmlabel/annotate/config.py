"""Parameters of the weightlessness-state auto-labelling (``wmlabel annotate``).

All lengths in metres, durations in seconds. The defaults and the readings behind them are in
``docs/labelling.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from wmlabel.configio import config_from_dict, config_to_dict
from wmlabel.errors import InputError

SUPPORT_RULES = ("load", "contact")


@dataclass
class AnnotateConfig:
    """How contacts, support and the weightless interval are decided.

    - ``contact_distance_m``: a robot collision geom within this distance of a scene geom or the
      ground is in contact (MuJoCo collision margin on the scene geoms; penetration counts too).
    - ``contact_release_distance_m``: hysteresis of a body's contact state, as the retargeter's stance states
      have: a body comes into contact within ``contact_distance_m`` and leaves it only once farther than this,
      so a body hovering about the contact distance (a pelvis settling on a seat) does not flicker. None
      (default): twice the contact distance (0.04 m).
    - ``min_contact_duration_s``: per body, contact runs and gaps shorter than this are removed
      (gaps first, then runs), so single-frame flickers neither start nor split an interval.
    - ``min_interval_duration_s``: the same minimum duration for the weightless interval itself: pieces of I
      and gaps between them shorter than this are removed (gaps first), so one sit is one interval.
    - ``support_rule``: ``"load"`` (default) — a foot counts in C(t) only when it carries more than
      ``load_share_threshold`` of the vertical load in a quasi-static force balance; ``"contact"`` —
      every contact counts, as the paper's text reads literally.
    - ``load_share_threshold``: None (default) = the mass share of the foot's own leg plus
      ``load_share_margin``: a resting leg puts up to its own weight on its foot (G1: 21.6 % of the
      body per leg), so a foot supports when it also holds up at least ``load_share_margin`` (10 %)
      of the body's weight beyond that (G1: 0.316). A number overrides it for every foot.
    - ``support_tolerance_m``: P(t) counts as inside S(t) when it is at most this far outside the hull.
    - ``support_normal_min_z``: a sole contact adds to S(t) only on a surface whose normal has at
      least this upward component (ground, or the top of a box; not a wall).
    - ``friction_coefficient``: friction of the force balance's contact pyramids (None: the scene's).
    - ``load_regularization``: ridge weight that makes the force balance's solution unique
      (spreads load instead of picking an arbitrary sparse basis); unitless, forces in units of m·g.
    - ``root_contact_bodies``: robot bodies whose contacts count like a contact of the root body
      (pelvis): they are non-foot contacts for the interval and are listed as supporting, but add no
      joints to A(t). None (default): the hip and thigh links (bodies moved by a joint whose name
      contains "hip"), which touch a seat together with the pelvis — see docs/labelling.md.
    """

    contact_distance_m: float = 0.02
    contact_release_distance_m: float | None = None
    min_contact_duration_s: float = 0.1
    min_interval_duration_s: float = 0.2
    support_rule: str = "load"
    load_share_threshold: float | None = None
    load_share_margin: float = 0.10
    support_tolerance_m: float = 0.01
    support_normal_min_z: float = 0.7
    friction_coefficient: float | None = None
    load_regularization: float = 1e-3
    root_contact_bodies: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.root_contact_bodies is not None:
            self.root_contact_bodies = tuple(self.root_contact_bodies)
        if self.support_rule not in SUPPORT_RULES:
            raise InputError(f"support_rule must be one of {', '.join(SUPPORT_RULES)}, got '{self.support_rule}'")
        for name in (
            "contact_distance_m",
            "min_contact_duration_s",
            "min_interval_duration_s",
            "support_tolerance_m",
            "load_regularization",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {v}")
        r = self.contact_release_distance_m
        if r is not None and not (math.isfinite(r) and r >= self.contact_distance_m):
            raise InputError(
                f"contact_release_distance_m ({r}) must be finite and not below "
                f"contact_distance_m ({self.contact_distance_m})"
            )
        if self.load_share_threshold is not None and not (0.0 <= self.load_share_threshold < 1.0):
            raise InputError(f"load_share_threshold must be in [0, 1), got {self.load_share_threshold}")
        if not (0.0 <= self.load_share_margin < 1.0):
            raise InputError(f"load_share_margin must be in [0, 1), got {self.load_share_margin}")
        if not (-1.0 <= self.support_normal_min_z <= 1.0):
            raise InputError(f"support_normal_min_z must be in [-1, 1], got {self.support_normal_min_z}")
        if self.friction_coefficient is not None and not (
            self.friction_coefficient >= 0 and math.isfinite(self.friction_coefficient)
        ):
            raise InputError(f"friction_coefficient must be >= 0, got {self.friction_coefficient}")

    @property
    def release_distance_m(self) -> float:
        """The release distance in use: the configured one, or twice the contact distance."""
        r = self.contact_release_distance_m
        return 2.0 * self.contact_distance_m if r is None else float(r)

    @property
    def replay_distance_m(self) -> float:
        """The collision margin the contact replay needs: contacts up to the release distance are seen."""
        return self.release_distance_m

    def to_dict(self) -> dict:
        """The settings as plain data (tuples as lists), as stored in a labels file's ``params``."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict, path: str | Path | None = None) -> AnnotateConfig:
        """Settings from a table; an unknown key is an :class:`InputError` naming ``path`` and the key. A labels
        file's ``params`` also hold the values annotate derived (keys ending in :data:`DERIVED_SUFFIX`): pass
        :func:`settings_of` of them."""
        return config_from_dict(cls, d, path=path, where="annotate")


#: suffix of the keys annotate adds to its settings in a labels file's ``params`` (the values it derived and used)
DERIVED_SUFFIX = "_used"


def settings_of(params: dict) -> dict:
    """The settings part of a labels file's ``params``: the derived ``*_used`` values left out."""
    return {k: v for k, v in params.items() if not k.endswith(DERIVED_SUFFIX)}
