"""One texture per material, for meshes whose parts keep separate textures (ICT-FaceKit)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from facesynth.images import Photo
from facesynth.render import TexturedMesh
from facesynth.template import Template
from facesynth.texture.atlas import AtlasTexture, TextureBlend, extract_atlas, prepare_views, split_bands
from facesynth.texture.parts import part_photos
from facesynth.texture.weights import RAMP_PX

__all__ = ["extract_material_textures", "template_textures"]


def extract_material_textures(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    size: int = 2048,
    colour_consistency: bool = True,
    ramp_px: float = RAMP_PX,
    progress: Callable[[str], None] | None = None,
    triangle_photos: NDArray[np.int64] | None = None,
    blend: TextureBlend = "multiband",
) -> dict[str, AtlasTexture]:
    """A texture per material (:meth:`TexturedMesh.texture_groups`), largest first.

    The photographs' z-buffers are of the whole mesh (parts hide one another); colour
    corrections are estimated on the largest material and applied to all. A single-material
    mesh gives one texture under the name ``""``. ``triangle_photos``: see
    :func:`facesynth.texture.atlas.extract_atlas`, and so is ``blend``.
    """
    views = prepare_views(mesh, photos, ramp_px, progress)
    bands = [split_bands(p.image) for p in photos] if blend == "multiband" else None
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
            blend=blend,
            bands=bands,
        )
        corrections = atlas.corrections
        out[name] = atlas
    return out


def template_textures(
    template: Template,
    vertices: NDArray[np.float64],
    photos: Sequence[Photo],
    size: int,
    *,
    blend: TextureBlend = "multiband",
    register: bool = True,
) -> tuple[TexturedMesh, dict[str, AtlasTexture]]:
    """The mesh ``vertices`` (template topology, (V, 3) float64) and its textures per material
    from ``photos`` (§3, with the §3.4 part assignments: eyes and teeth frontal, ears from the
    side: :func:`facesynth.texture.parts.part_photos`), blended by ``blend``
    (:func:`facesynth.texture.atlas.extract_atlas`), after ``register``-ing the photographs
    to each other on the mesh (:func:`facesynth.texture.registration.register_photos`)."""
    mesh = TexturedMesh.from_template(template, vertices)
    if register:
        from facesynth.texture.registration import register_photos

        photos = register_photos(mesh, photos).photos
    textures = extract_material_textures(
        mesh,
        photos,
        size=size,
        triangle_photos=part_photos(template, vertices, photos, triangles=mesh.triangles),
        blend=blend,
    )
    return mesh, textures
