"""The generic head template (§2): geometry, parts, landmark sets, and the ICT-FaceKit loader."""

from facesynth.template.ict import ict_shape_names, load_ict_shape, load_template, template_data
from facesynth.template.model import LandmarkSet, Template, vertex_normals

__all__ = [
    "LandmarkSet",
    "Template",
    "ict_shape_names",
    "load_ict_shape",
    "load_template",
    "template_data",
    "vertex_normals",
]
