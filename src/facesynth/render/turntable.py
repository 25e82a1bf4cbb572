"""Turntable pictures: a textured head seen from every side, in one strip."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.render.mesh import TexturedMesh
from facesynth.render.shade import render_textured
from facesynth.rotation import view_direction, view_rotation
from facesynth.typing import F64

__all__ = ["TURNTABLE_AZIMUTHS", "turntable", "turntable_camera"]

# Front, three-quarter and profile views on both sides, and the back.
TURNTABLE_AZIMUTHS = (-90.0, -45.0, 0.0, 45.0, 90.0, 180.0)
# Field of view the head's bounding sphere fills (degrees): a portrait lens's.
FIELD_DEG = 20.0


def turntable_camera(
    centre: ArrayLike, radius: float, azimuth_deg: float, elevation_deg: float = 0.0, size: int = 384
) -> Camera:
    """A camera looking at ``centre`` from ``azimuth_deg`` / ``elevation_deg`` (DESIGN.md's view
    hint convention), far enough for a sphere of ``radius`` to fill about 90 % of the image."""
    if not (np.isfinite(radius) and radius > 0):
        raise InputError(f"radius: expected a positive length, got {radius!r}")
    if not (isinstance(size, int) and 16 <= size <= 8192):
        raise InputError(f"size: expected 16..8192 pixels, got {size!r}")
    c = np.asarray(centre, dtype=np.float64)
    half = np.radians(FIELD_DEG / 2.0)
    distance = radius / np.sin(half)
    f = 0.45 * size / np.tan(half)
    R = view_rotation(azimuth_deg, elevation_deg)
    position = c + distance * view_direction(azimuth_deg, elevation_deg)
    return Camera.centred(R, -R @ position, float(f), size, size)


def turntable(
    mesh: TexturedMesh,
    texture: ArrayLike | Mapping[str, ArrayLike],
    *,
    azimuths_deg: Sequence[float] = TURNTABLE_AZIMUTHS,
    elevation_deg: float = 0.0,
    size: int = 384,
    background: tuple[float, float, float] = (0.5, 0.5, 0.5),
) -> F64:
    """(size, size * len(azimuths_deg), 3) the textured ``mesh`` rendered around its centre,
    one view per azimuth, side by side over a grey ``background``."""
    if not azimuths_deg:
        raise InputError("azimuths_deg: expected at least one view")
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    # Framed on the bounding box's height: a head with its neck and shoulders fills the image
    # from top to bottom, whichever way it turns.
    radius = 0.5 * float(hi[1] - lo[1])
    panels = []
    for az in azimuths_deg:
        cam = turntable_camera(centre, radius, az, elevation_deg, size)
        colour, coverage = render_textured(cam, mesh, texture)
        bg = np.asarray(background, dtype=np.float64)
        panels.append(colour + (1.0 - coverage[:, :, None]) * bg)
    out: F64 = np.concatenate(panels, axis=1)
    return out
