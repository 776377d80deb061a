"""Several reference clips behind one timeline, so that each environment can track its own clip.

The clips' frames are concatenated along time into one :class:`~wmtrain.env.reference.Reference`
(``library.reference``); an environment tracking clip c runs a global frame index k in
[start_c, start_c + T_c − 1]. Everything indexed by frame (observations, rewards, the WM's future
reference frames) therefore works unchanged with ``reference.dof_pos_rad[k]``. Each clip keeps its own
scene: the scenes must have the same boxes in number and shape type (e.g. one chair of three heights),
so that switching an environment's clip only rewrites the box geoms' size and pose in its model.
"""

from __future__ import annotations

import copy

import numpy as np

from wmlabel.errors import InputError

from .reference import Reference

_ARRAYS = (
    "dof_pos_rad",
    "dof_vel_rad_s",
    "root_pos_m",
    "root_quat_wxyz",
    "root_lin_vel_m_s",
    "root_ang_vel_rad_s",
    "body_pos_m",
)


class MotionLibrary:
    """Clips ``refs`` (same robot, joints, bodies and control period) on one concatenated timeline."""

    def __init__(self, refs: list[Reference]):
        if not refs:
            raise InputError("a motion library needs at least one clip")
        r0 = refs[0]
        for r in refs[1:]:
            if r.joint_names != r0.joint_names or r.body_names != r0.body_names or abs(r.dt_s - r0.dt_s) > 1e-12:
                raise InputError(f"clip '{r.clip_id}' differs from '{r0.clip_id}' in joints, bodies or control period")
        self.clips = list(refs)
        self.lengths = np.array([r.num_steps for r in refs], dtype=np.int64)
        self.starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        if len(refs) == 1:
            self.reference = r0
        else:
            self.reference = copy.copy(r0)
            self.reference.clip_id = "+".join(r.clip_id for r in refs)
            for name in _ARRAYS:
                setattr(self.reference, name, np.concatenate([getattr(r, name) for r in refs], axis=0))

    @property
    def num_clips(self) -> int:
        return len(self.clips)

    @property
    def clip_ids(self) -> list[str]:
        return [r.clip_id for r in self.clips]

    def first_frame(self, clip: np.ndarray) -> np.ndarray:
        """Global index of each clip's first frame."""
        return self.starts[clip]

    def last_frame(self, clip: np.ndarray) -> np.ndarray:
        """Global index of each clip's last frame."""
        return self.starts[clip] + self.lengths[clip] - 1

    def sample_clips(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` clip indices drawn uniformly (each environment draws its clip at every reset)."""
        return rng.integers(0, self.num_clips, size=n)


def as_library(reference) -> MotionLibrary:
    """A library from one Reference, a list of them, or a library (returned as is)."""
    if isinstance(reference, MotionLibrary):
        return reference
    if isinstance(reference, Reference):
        return MotionLibrary([reference])
    return MotionLibrary(list(reference))


def scene_geom_params(model) -> dict[str, np.ndarray]:
    """The world body's geoms (ground and scene boxes): type, size, pose (wxyz) and the compiled bounding
    sphere and box the collision broad phase uses."""
    g = np.nonzero(model.geom_bodyid == 0)[0]
    return {
        "ids": g,
        "type": model.geom_type[g].copy(),
        **{f: getattr(model, f"geom_{f}")[g].copy() for f in ("size", "pos", "quat", "rbound", "aabb")},
    }


def check_same_scene_layout(params: list[dict], clip_ids: list[str]) -> None:
    """Clips whose scenes cannot share one model layout are refused (one-line reason)."""
    p0 = params[0]
    for p, cid in zip(params[1:], clip_ids[1:], strict=True):
        if len(p["ids"]) != len(p0["ids"]) or np.any(p["ids"] != p0["ids"]) or np.any(p["type"] != p0["type"]):
            raise InputError(
                f"clip '{cid}' has a scene of other boxes than clip '{clip_ids[0]}'; a motion library needs "
                "scenes of the same boxes (sizes and places may differ)"
            )
