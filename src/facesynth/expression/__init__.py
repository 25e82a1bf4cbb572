"""Expressions (§4): subjects, global and localized blends, painting."""

from facesynth.expression.blend import blend_vertices, global_weights, weight_column
from facesynth.expression.model import Expression, Subject
from facesynth.expression.paint import Brush, PaintCanvas
from facesynth.expression.regions import REGIONS, region_memberships, regional_weights
from facesynth.expression.render_blend import (
    gaze_rotation,
    gaze_vertices,
    head_pose_rotation,
    pose_centre,
    posed_vertices,
    render_blend,
    render_textured_blend,
)
from facesynth.expression.synthetic import EXPRESSION_RECIPES, synthetic_subject

__all__ = [
    "EXPRESSION_RECIPES",
    "REGIONS",
    "Brush",
    "Expression",
    "PaintCanvas",
    "Subject",
    "blend_vertices",
    "gaze_rotation",
    "gaze_vertices",
    "global_weights",
    "head_pose_rotation",
    "pose_centre",
    "posed_vertices",
    "region_memberships",
    "regional_weights",
    "render_blend",
    "render_textured_blend",
    "synthetic_subject",
    "weight_column",
]
