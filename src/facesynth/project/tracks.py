"""Feature tracks of one expression's photographs, where the head is (shared by the pose stage
and the self-calibration)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation

from facesynth.camera import Camera
from facesynth.pose import FeatureTracks, find_tracks
from facesynth.render import rasterize
from facesynth.template import Template

__all__ = ["TRACK_REGION_MARGIN", "head_tracks"]

# Features are looked for this far (a fraction of the photograph's longer side) beyond the
# template's projection: the person's head is the template's only roughly (hair, ears).
TRACK_REGION_MARGIN = 0.02


def head_tracks(
    template: Template, cameras: Mapping[str, Camera], images: Mapping[str, NDArray[np.floating]]
) -> FeatureTracks:
    """:func:`facesynth.pose.find_tracks` over ``images`` inside the projection of the template
    (in the frame of ``cameras``, the pose stage's) grown by :data:`TRACK_REGION_MARGIN`."""
    regions = {}
    for view, cam in cameras.items():
        cover = rasterize(cam, template.vertices, template.triangles).mask
        grow = max(3, int(TRACK_REGION_MARGIN * max(cam.width, cam.height)))
        regions[view] = binary_dilation(cover, iterations=grow)
    return find_tracks({v: images[v] for v in cameras}, regions)
