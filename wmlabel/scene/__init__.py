"""Scenes of boxes (chair, bed, wall) plus the ground: data model, presets, MuJoCo build."""

from wmlabel.scene.model import Box, Scene, build_model, build_spec, scene_geom_ids
from wmlabel.scene.presets import PRESETS, preset

__all__ = ["Box", "PRESETS", "Scene", "build_model", "build_spec", "preset", "scene_geom_ids"]
