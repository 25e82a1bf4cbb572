"""Ground-truth photographs of a real textured head scan (the LPS head, CC BY 3.0).

The scan is rendered with its own 4096² texture from known cameras by facesynth's renderer;
those renders are the "photographs" of texture-extraction tests, with everything known.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.images import Photo, load_image
from facesynth.paths import LPS_HEAD_TO_CM, lps_head_dir
from facesynth.render import TexturedMesh, render_textured
from facesynth.rotation import view_direction, view_rotation
from facesynth.typing import F32

__all__ = ["ScanScene", "load_lps_head", "lps_scene"]

# The scan's face centre (cm, after metres -> cm) and a comfortable portrait distance.
LPS_CENTRE = np.array([0.0, -2.0, -4.0])
DISTANCE_CM = 70.0
FOCAL_PX = 2000.0
# (azimuth, elevation) of the default views; the last is held out.
DEFAULT_VIEWS = ((-60.0, 5.0), (-30.0, -5.0), (0.0, 8.0), (30.0, -4.0), (60.0, 6.0), (15.0, 2.0))


@cache
def load_lps_head(root: Path | None = None) -> tuple[TexturedMesh, F32]:
    """The scan (cm, +y up, face toward +z) and its texture (EXIF rotation ignored, as its tag is wrong)."""
    folder = lps_head_dir(root)
    mesh = TexturedMesh.from_obj(folder / "head.obj", scale=LPS_HEAD_TO_CM)
    texture = load_image(folder / "lambertian.jpg", apply_exif=False)
    return mesh, texture


@dataclass(frozen=True, eq=False)
class ScanScene:
    """The scan, its texture, and its rendered photographs (one per view)."""

    mesh: TexturedMesh
    texture: F32
    photos: list[Photo]


def lps_camera(azimuth_deg: float, elevation_deg: float, size: int = 1024) -> Camera:
    R = view_rotation(azimuth_deg, elevation_deg)
    centre = LPS_CENTRE + DISTANCE_CM * view_direction(azimuth_deg, elevation_deg)
    return Camera.centred(R, -R @ centre, FOCAL_PX * size / 1024, size, size)


def lps_scene(views: tuple[tuple[float, float], ...] = DEFAULT_VIEWS, size: int = 1024) -> ScanScene:
    """Render the scan from the given (azimuth, elevation) views at ``size``²."""
    mesh, texture = load_lps_head()
    photos = []
    for k, (az, el) in enumerate(views):
        cam = lps_camera(az, el, size)
        image, _ = render_textured(cam, mesh, texture, supersample=3)
        photos.append(Photo(name=f"view{k}", camera=cam, image=image.astype(np.float32)))
    return ScanScene(mesh=mesh, texture=texture, photos=photos)
