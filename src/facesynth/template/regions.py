"""Points derived from the template's named regions, for meshes in its topology."""

from __future__ import annotations

from collections.abc import Mapping

from numpy.typing import ArrayLike

from facesynth.checks import as_array
from facesynth.template.ict import template_regions
from facesynth.typing import F64

__all__ = ["face_centre"]


def face_centre(vertices: ArrayLike, regions: Mapping[str, tuple[int, int]] | None = None) -> F64:
    """(3,) float64 centre of the face's bounding box: the midpoint of the per-axis minimum and
    maximum of the vertices up to the end of the ``face`` region (the point cameras look at and
    view directions are taken from: the thumbnails, the animation's portrait camera, the view
    textures).

    Args:
        vertices: (V, 3) a mesh in the template's topology (a shorter array is used as far as it
            goes).
        regions: the template's regions (:attr:`Template.regions`); default
            :func:`~facesynth.template.template_regions`, read without loading the mesh.
    """
    v = as_array(vertices, "vertices", ("V", 3))
    stop = (template_regions() if regions is None else regions)["face"][1]
    face = v[:stop]
    centre: F64 = 0.5 * (face.min(axis=0) + face.max(axis=0))
    return centre
