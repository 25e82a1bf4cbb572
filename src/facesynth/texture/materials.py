"""One texture per material, for meshes whose parts keep separate textures (ICT-FaceKit)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import TexturedMesh
from facesynth.template import Template
from facesynth.texture.atlas import (
    AtlasTexture,
    PreparedView,
    TextureBlend,
    blend_points,
    extract_atlas,
    prepare_views,
    split_bands,
)
from facesynth.texture.fill import SurfaceFill, surface_fill
from facesynth.texture.occluders import occluder_candidates, reject_occluders
from facesynth.texture.parts import part_photos
from facesynth.texture.weights import RAMP_PX
from facesynth.typing import F64

__all__ = ["FILL_SIGMA_PX", "extract_material_textures", "template_textures"]

# The blur (Gaussian standard deviation, the photograph's pixels) of the colours the fill starts
# from: a vertex of the template is a few pixels across in a photograph of the face.
FILL_SIGMA_PX = 3.0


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
    fill_region: NDArray[np.bool_] | None = None,
    occluder_triangles: NDArray[np.bool_] | None = None,
) -> dict[str, AtlasTexture]:
    """A texture per material (:meth:`TexturedMesh.texture_groups`), largest first.

    The photographs' z-buffers are of the whole mesh (parts hide one another); colour
    corrections are estimated on the largest material and applied to all. A single-material
    mesh gives one texture under the name ``""``. ``triangle_photos``: see
    :func:`facesynth.texture.atlas.extract_atlas`, and so is ``blend``.

    ``fill_region`` (V,) bool: the vertices (e.g. the skin) whose texels the photographs barely
    see take their colour from the surface around them (:mod:`facesynth.texture.fill`); the
    colour corrections are then estimated on those vertices.

    ``occluder_triangles`` (T,) bool: triangles of skin from which a photograph that sees
    something else there (hair hanging in front of it) is dropped where another sees the skin
    (:func:`facesynth.texture.occluders.reject_occluders`).
    """
    views = prepare_views(mesh, photos, ramp_px, progress)
    occluded: dict[str, int] = {}
    if occluder_triangles is not None:
        rejection = reject_occluders(mesh, views, occluder_triangles, triangle_photos)
        triangle_photos, occluded = rejection.triangle_photos, rejection.dropped
    out: dict[str, AtlasTexture] = {}
    corrections = None
    fill = None
    if fill_region is not None:
        fill, corrections = _surface_fill(mesh, views, fill_region, colour_consistency, triangle_photos)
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
            fill=fill,
        )
        corrections = atlas.corrections
        out[name] = replace(atlas, occluded=occluded)
    return out


def vertex_photos(
    triangles: NDArray[np.integer], triangle_photos: NDArray[np.int64], n_vertices: int
) -> NDArray[np.int64]:
    """(V,) the photographs (bitmask) every triangle around a vertex allows: a vertex on the
    border of a part limited to some photographs (an ear, to the side views) is limited too.
    A vertex of no triangle allows every photograph (-1)."""
    tris = np.asarray(triangles, dtype=np.int64)
    allowed = np.full(n_vertices, -1, dtype=np.int64)
    bits = np.repeat(np.asarray(triangle_photos, dtype=np.int64), tris.shape[1])
    np.bitwise_and.at(allowed, tris.ravel(), bits)
    return allowed


def _surface_fill(
    mesh: TexturedMesh,
    views: list[PreparedView],
    region: NDArray[np.bool_],
    colour_consistency: bool,
    triangle_photos: NDArray[np.int64] | None = None,
) -> tuple[SurfaceFill, dict[str, tuple[F64, F64]]]:
    """The fill of ``region`` from the photographs' colours at its vertices (each photograph
    blurred by :data:`FILL_SIGMA_PX`, so a vertex takes its patch's colour), and the colour
    corrections estimated there. ``triangle_photos`` limits each vertex to the photographs all
    its triangles allow (:func:`vertex_photos`), as the texels are."""
    reg = np.asarray(region, dtype=bool)
    if reg.shape != (len(mesh.vertices),):
        raise InputError(f"fill_region: expected ({len(mesh.vertices)},) bool, got shape {reg.shape}")
    idx = np.nonzero(reg)[0]
    allowed = None
    if triangle_photos is not None:
        tp = np.asarray(triangle_photos, dtype=np.int64)
        if tp.shape != (len(mesh.triangles),):
            raise InputError(f"triangle_photos: expected one bitmask per triangle ({len(mesh.triangles)})")
        allowed = np.ascontiguousarray(vertex_photos(mesh.triangles, tp, len(mesh.vertices))[idx])
    blurred = [(replace(p, image=split_bands(p.image, FILL_SIGMA_PX)[0]), z, f) for p, z, f in views]
    w, c, corrections = blend_points(
        mesh.vertices[idx], mesh.normals[idx], blurred, colour_consistency=colour_consistency, allowed=allowed
    )
    weights = np.zeros(len(reg))
    colours = np.full((len(reg), 3), np.nan)
    weights[idx] = w
    seen = w > 0
    colours[idx[seen]] = c[seen] / w[seen, None]
    return surface_fill(mesh.triangles, weights, colours, reg), corrections


def template_textures(
    template: Template,
    vertices: NDArray[np.float64],
    photos: Sequence[Photo],
    size: int,
    *,
    blend: TextureBlend = "multiband",
    register: bool = True,
    fill: bool = True,
    occluders: bool = True,
) -> tuple[TexturedMesh, dict[str, AtlasTexture]]:
    """The mesh ``vertices`` (template topology, (V, 3) float64) and its textures per material
    from ``photos`` (§3, with the §3.4 part assignments: eyes and teeth frontal, ears from the
    side: :func:`facesynth.texture.parts.part_photos`), blended by ``blend``
    (:func:`facesynth.texture.atlas.extract_atlas`), after ``register``-ing the photographs
    to each other on the mesh (:func:`facesynth.texture.registration.register_photos`). With
    ``fill``, what the photographs barely see of the skin takes its colour from the skin around
    it (:func:`skin_region`, :mod:`facesynth.texture.fill`)."""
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
        fill_region=skin_region(template) if fill else None,
        occluder_triangles=occluder_candidates(template, mesh.triangles) if occluders else None,
    )
    return mesh, textures


def skin_region(template: Template) -> NDArray[np.bool_]:
    """(V,) bool, the template's skin: the face, the rest of the head and the neck (not the
    eyes, the mouth's inside, the teeth or the lashes)."""
    out = np.zeros(len(template.vertices), dtype=bool)
    out[template.region("face")] = True
    out[template.region("head_and_neck")] = True
    return out
