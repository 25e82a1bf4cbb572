"""Per-photograph face textures of a built expression, for view-dependent rendering (§3.3) in
the studio's real-time view.

For each photograph k of the expression, the face's texture from that photograph alone and its
blending weight ``m_k = F_k P_k`` (feathering x positional certainty, §3.2) in the alpha
channel (:func:`facesynth.texture.view_dependent.view_tiles`), all in the face's UV square, side
by side in one RGBA image
``PROJECT/expressions/E/view_textures_SIZE.png`` (tile k covers u in [k/K, (k+1)/K]). With
each photograph's direction (from the face's centre towards its camera, model frame) a renderer
blends them per fragment with the paper's view weights: ``sum_k V_k m_k c_k / sum_k V_k m_k``
(:func:`facesynth.texture.view_dependent.view_weights`). The colours are corrected by the same
gains and offsets as the view-independent texture, so the two agree where they overlap. Cached
beside the expression and recomputed only when its mesh, cameras, annotations or photographs
change.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facesynth.errors import ProjectError
from facesynth.fileio import atomic_write_json
from facesynth.project.model import load_project
from facesynth.project.state import digest_files

__all__ = ["ViewTextures", "expression_view_textures"]

FACE_MATERIAL = "M_Face"


@dataclass(frozen=True)
class ViewTextures:
    """Where the tiles are and what they show.

    Attributes:
        image: the RGBA PNG, K tiles of ``size`` x ``size`` side by side.
        views: the photographs' names, in tile order.
        directions: (K, 3) unit directions from the face's centre towards each camera.
        size: side of a tile, pixels.
    """

    image: Path
    views: tuple[str, ...]
    directions: tuple[tuple[float, float, float], ...]
    size: int


def expression_view_textures(
    root: str | os.PathLike[str], expression: str, *, size: int = 512
) -> ViewTextures:
    """The view textures of a built expression (computed on first use, then cached).

    Raises:
        ProjectError: the expression is unknown or has no fitted mesh and cameras yet.
    """
    from facesynth.images import save_image
    from facesynth.render import TexturedMesh
    from facesynth.template import load_template
    from facesynth.template.regions import face_centre
    from facesynth.texture.photos import load_photos
    from facesynth.texture.view_dependent import view_tiles

    project = load_project(root)
    project.require(expression)
    folder = project.folder(expression)
    if not (folder.annotations.is_file() and folder.is_posed()):
        raise ProjectError(f"expression {expression!r} has no fitted mesh and cameras yet")
    inputs = [folder.annotations, folder.cameras, folder.mesh]
    ann = folder.load_annotations()
    cams = folder.load_cameras()
    photo_files = [p for v in ann.images if (p := ann.image_path(v)) is not None]
    masks = folder.mask_files(list(ann.images))
    digest = digest_files([*inputs, *photo_files, *masks], [size, "view-textures@1"])
    out, stamp = folder.view_textures(size)
    try:
        doc = json.loads(stamp.read_text())
        if out.is_file() and doc.get("digest") == digest:
            return ViewTextures(out, tuple(doc["views"]), tuple(map(tuple, doc["directions"])), size)
    except (OSError, ValueError, KeyError):
        pass
    template = load_template()
    vertices = folder.read_vertices()
    mesh = TexturedMesh.from_template(template, vertices)
    photos = folder.with_masks(load_photos(ann, cams, error=ProjectError))
    # The template, not the caller, decides the materials: a missing one is the project's error
    # (the studio answers 404), checked here before the texture stage would call it an input error.
    if FACE_MATERIAL not in {name for name, _, _ in mesh.texture_groups()}:
        raise ProjectError(f"the template has no {FACE_MATERIAL} material")
    result = view_tiles(
        mesh, photos, size=size, material=FACE_MATERIAL, centre=face_centre(vertices, template.regions)
    )
    save_image(out, np.concatenate(result.tiles, axis=1))
    directions = tuple((float(d[0]), float(d[1]), float(d[2])) for d in result.directions)
    atomic_write_json(
        stamp, {"digest": digest, "views": list(result.views), "directions": [list(d) for d in directions]}
    )
    return ViewTextures(out, result.views, directions, size)
