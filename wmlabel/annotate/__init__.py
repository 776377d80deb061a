"""The paper's weightlessness-state auto-labelling: contacts, CoM vs support, interval, weightless joints.

Library API::

    from wmlabel.annotate import AnnotateConfig, annotate, summarize
    labels = annotate(motion, profile, scene, AnnotateConfig(support_rule="load"))
    labels.metadata["summary"]  # == summarize(labels)
"""

from wmlabel.annotate.config import SUPPORT_RULES, AnnotateConfig
from wmlabel.annotate.hierarchy import active_joints, body_joint_masks, parent_path
from wmlabel.annotate.labels import segments, summarize, weightless_interval, wm_target
from wmlabel.annotate.pipeline import annotate, prepare_scene

__all__ = [
    "AnnotateConfig",
    "SUPPORT_RULES",
    "active_joints",
    "annotate",
    "body_joint_masks",
    "parent_path",
    "prepare_scene",
    "segments",
    "summarize",
    "weightless_interval",
    "wm_target",
]
