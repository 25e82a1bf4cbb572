"""The generic head template (§2): geometry, parts, landmark sets, and the ICT-FaceKit loader."""

from facesynth.template.ict import (
    ict_shape_names,
    load_ict_shape,
    load_template,
    template_data,
    template_regions,
)
from facesynth.template.landmarks import IBUG_POSE, IBUG_REFINE
from facesynth.template.model import LandmarkSet, Template, vertex_normals
from facesynth.template.shape_model import compose_shape, mode_fields, random_identity

__all__ = [
    "IBUG_POSE",
    "IBUG_REFINE",
    "LandmarkSet",
    "Template",
    "compose_shape",
    "ict_shape_names",
    "load_ict_shape",
    "load_template",
    "mode_fields",
    "random_identity",
    "template_data",
    "template_regions",
    "vertex_normals",
]
