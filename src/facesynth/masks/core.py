"""What of a photograph is the person for certain, from the marks placed on it."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.typing import B

__all__ = ["MARKS_ERODE", "marked_face"]

# The marks' hull is eroded by this fraction of its height: a detected jawline point may sit a
# pixel or two past the cheek's outline, a hand-placed one a little more.
MARKS_ERODE = 0.03


def marked_face(points: NDArray[np.floating], width: int, height: int, erode: float = MARKS_ERODE) -> B:
    """(height, width) bool, the convex hull of a photograph's marks (``points``: (N, 2) pixels,
    N >= 3), eroded by ``erode`` times the hull's height.

    Every mark is on the person, and the marks of a face (the landmarks' jawline, brows, eyes,
    nose and mouth) enclose a convex patch of it: unlike the projection of the fitted model,
    whose outline is the template's wherever no mark holds it, this patch is the photograph's
    own evidence. (On the LPS renders from +-25 deg the model's far cheek reached 10-20 px past
    the person's, and counted as certain it kept the black background in the mask: dark streaks
    down both cheeks of the texture.) Empty when the points span no area."""
    pts = as_array(points, "points", ("N", 2), finite=True)
    if len(pts) < 3:
        raise InputError(f"points: expected at least 3 marks, got {len(pts)}")
    hull = np.zeros((height, width), dtype=np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(np.round(pts).astype(np.int32)), 1)
    r = round(erode * float(np.ptp(pts[:, 1])))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    face: B = np.asarray(cv2.erode(hull, disc) if r > 0 else hull).astype(bool)
    return face
