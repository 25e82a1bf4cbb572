"""Rendered thumbnails of built expressions (the studio's gallery, §5), cached beside them."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.errors import InputError, NotFoundError
from facesynth.fileio import atomic_write_json
from facesynth.project.model import load_project
from facesynth.project.state import digest_files
from facesynth.rotation import view_direction, view_rotation

__all__ = ["expression_thumbnail"]

THUMB_AZIMUTH_DEG = 15.0
THUMB_ELEVATION_DEG = 5.0
THUMB_DISTANCE = 60.0  # cm, the template's units
THUMB_FOCAL_PER_512 = 1200.0


def expression_thumbnail(root: str | os.PathLike[str], expression: str, *, size: int = 256) -> Path:
    """``PROJECT/expressions/E/thumbnail_SIZE.png``: the textured mesh from a three-quarter view,
    re-rendered only when the mesh or a texture changed.

    Raises:
        NotFoundError: (a ProjectError) the expression is unknown or not built up to its texture
            yet.
    """
    from facesynth.images import load_image, save_image
    from facesynth.render import TexturedMesh, render_textured
    from facesynth.template import load_template
    from facesynth.template.regions import face_centre

    if not (isinstance(size, int) and 32 <= size <= 1024):
        raise InputError(f"size: expected 32..1024 pixels, got {size!r}")
    project = load_project(root)
    project.require(expression)
    folder = project.folder(expression)
    if not (folder.mesh.is_file() and folder.mtl.is_file()):
        raise NotFoundError(f"expression {expression!r} is not built yet (no textured mesh)")
    by_material = folder.texture_files()
    files = list(by_material.values())
    digest = digest_files([folder.mesh, folder.mtl, *files], [size])
    out, stamp = folder.thumbnail(size)
    try:
        if out.is_file() and json.loads(stamp.read_text()).get("digest") == digest:
            return out
    except (OSError, ValueError):
        pass
    template = load_template()
    vertices = folder.read_vertices()
    mesh = TexturedMesh.from_template(template, vertices)
    centre = face_centre(vertices, template.regions)
    R = view_rotation(THUMB_AZIMUTH_DEG, THUMB_ELEVATION_DEG)
    eye = centre + THUMB_DISTANCE * view_direction(THUMB_AZIMUTH_DEG, THUMB_ELEVATION_DEG)
    camera = Camera.centred(R, -R @ eye, THUMB_FOCAL_PER_512 * size / 512, size, size)
    textures = {name: load_image(path) for name, path in by_material.items()}
    for name, _, _ in mesh.texture_groups():  # a hand-made MTL may leave parts untextured
        textures.setdefault(name, np.full((4, 4, 3), 0.5, dtype=np.float32))
    image, coverage = render_textured(camera, mesh, textures)
    background = np.full_like(image, 0.2)
    save_image(out, image * coverage[..., None] + background * (1.0 - coverage[..., None]))
    atomic_write_json(stamp, {"digest": digest})
    return out
