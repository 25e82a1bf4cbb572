"""One texture per material, for meshes whose parts keep separate textures (ICT-FaceKit)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from facesynth.render import TexturedMesh
from facesynth.texture.atlas import AtlasTexture, Photo, extract_atlas, prepare_views
from facesynth.texture.weights import RAMP_PX

__all__ = ["extract_material_textures"]


def extract_material_textures(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    size: int = 2048,
    colour_consistency: bool = True,
    ramp_px: float = RAMP_PX,
    progress: Callable[[str], None] | None = None,
    triangle_photos: NDArray[np.int64] | None = None,
) -> dict[str, AtlasTexture]:
    """A texture per material (:meth:`TexturedMesh.texture_groups`), largest first.

    The photographs' z-buffers are of the whole mesh (parts hide one another); colour
    corrections are estimated on the largest material and applied to all. A single-material
    mesh gives one texture under the name ``""``. ``triangle_photos``: see
    :func:`facesynth.texture.atlas.extract_atlas`.
    """
    views = prepare_views(mesh, photos, ramp_px, progress)
    out: dict[str, AtlasTexture] = {}
    corrections = None
    for name, tris, u_offset in mesh.texture_groups():
        atlas = extract_atlas(
            mesh,
            photos,
            size=size,
            colour_consistency=colour_consistency,
            ramp_px=ramp_px,
            triangles=tris,
            uv_offset=u_offset,
            views=views,
            corrections=corrections,
            triangle_photos=triangle_photos,
        )
        corrections = atlas.corrections
        out[name] = atlas
    return out
