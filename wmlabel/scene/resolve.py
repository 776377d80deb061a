"""The one scene resolution: a ``--scene`` / pipeline ``scene`` value → the :class:`Scene` a clip is labelled on.

A spec is one of

* ``None``: the scene stored in the clip's metadata (a labels file, or a motion annotated before);
* a :class:`Scene` or a scene dict (the demo assigns one per clip);
* ``"infer"`` (:data:`INFER`, any case, surrounding blanks ignored): the scene is fitted to where
  the motion rests (``wmlabel.scene.infer.infer_scene``), which also returns the per-candidate report;
* anything else: a preset spec (``chair:seat_height_m=0.25``), a scene file or a mesh file
  (``wmlabel.scene.io.load_scene``).

Scenes are in the frame their ``frame`` field names (robot or human), world Z-up, metres.
"""

from __future__ import annotations

from typing import Any

from wmlabel.errors import InputError
from wmlabel.scene.model import Scene

#: the scene value that asks for inference from the motion
INFER = "infer"


def is_infer(spec: Any) -> bool:
    """True when ``spec`` asks for the scene to be inferred from the motion."""
    return isinstance(spec, str) and spec.strip().lower() == INFER


def load_given_scene(spec: Any) -> Scene | None:
    """The scene a spec names without looking at any motion: None for ``None`` and ``"infer"``.

    Loading it once up front makes a bad spec or scene file fail before any clip is read."""
    if spec is None or is_infer(spec):
        return None
    if isinstance(spec, Scene):
        return spec
    if isinstance(spec, dict):
        return Scene.from_dict(spec)
    from wmlabel.scene.io import load_scene

    return load_scene(spec)


def resolve_scene(spec: Any, motion=None, profile=None, config=None, path=None) -> tuple[Scene, list[dict] | None]:
    """The scene for one clip, and the inference report (one dict per candidate) when it was inferred.

    ``motion`` (a :class:`~wmlabel.motion.RobotMotion` of ``profile``) is needed for ``"infer"`` and
    for ``None`` (its stored scene); ``config`` is the ``InferConfig`` for ``"infer"``; ``path`` names
    the clip's file in the error raised when ``spec`` is None and the clip has no stored scene."""
    if is_infer(spec):
        if motion is None or profile is None:
            raise InputError("scene 'infer' needs the clip's motion and robot profile")
        from wmlabel.scene.infer import infer_scene

        return infer_scene(motion, profile, config)
    if spec is None:
        stored = None if motion is None else motion.metadata.get("scene")
        if not stored:
            raise InputError("has no scene in its metadata: pass --scene", path)
        return Scene.from_dict(stored), None
    return load_given_scene(spec), None
