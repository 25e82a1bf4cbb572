"""Landmark accuracy: the normalised mean error against 68-point ground truth (iBUG / menpo);
a mouth's opening measured from a photograph's pixels (to judge tracked weights by)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from facesynth.checks import as_array
from facesynth.errors import FormatError, InputError
from facesynth.images import unit_range
from facesynth.typing import F64

__all__ = ["mouth_opening", "nme", "read_pts"]


def read_pts(path: str | os.PathLike[str]) -> F64:
    """(N, 2) points of an iBUG ``.pts`` file, shifted to DESIGN.md's pixel convention.

    iBUG's annotations count from 1 (the top-left pixel's centre is (1, 1)); facesynth's from 0.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8", errors="replace")
    if "{" not in text or "}" not in text:
        raise FormatError(f"{p}: not a .pts file (no {{ ... }} block)")
    body = text.split("{", 1)[1].split("}", 1)[0].split()
    try:
        values = np.array([float(v) for v in body])
    except ValueError:
        raise FormatError(f"{p}: the point block holds something other than numbers") from None
    if len(values) % 2:
        raise FormatError(f"{p}: an odd count of coordinates")
    return values.reshape(-1, 2) - 1.0


def nme(points: F64, truth: F64) -> float:
    """Mean point-to-point distance over the distance between the outer eye corners (iBUG 36
    and 45), the normalisation of the 300-W challenge (Sagonas et al. 2016)."""
    p = as_array(points, "points", (68, 2))
    t = as_array(truth, "truth", (68, 2))
    iod = float(np.linalg.norm(t[36] - t[45]))
    if not iod > 0:
        raise InputError("truth: the outer eye corners coincide")
    return float(np.mean(np.linalg.norm(p - t, axis=1)) / iod)


# The open mouth's cavity: clearly red, and dark (the lips and the tongue's front are lighter,
# skin and beard are not as red). Thresholds on sRGB in [0, 1], chosen on nersemble-074's
# three views, where the cavity so found agrees between the views (r 0.88-0.97 over the take).
CAVITY_RED_OVER_GREEN = 1.6
CAVITY_MAX_BRIGHTNESS = 0.55
CAVITY_MIN_RED = 0.1


def mouth_opening(image: ArrayLike, points: ArrayLike) -> float:
    """How open the mouth is in ``image`` (H, W, 3), from its pixels rather than a detector's
    lips: the square root of the largest dark-red region's area (the mouth's cavity) in a
    window between the nose tip and the chin, over the distance between the eyes' centres.
    ``points`` (68, 2): the face's landmarks, used only to place the window and the scale (a
    detector that misses an open mouth's lips still finds the nose and the eyes). About 0 for
    a closed mouth, 0.6-0.7 for a shout.

    Raises:
        InputError: not an RGB image or not 68 points.
    """
    import cv2

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3:
        raise InputError(f"image: expected (H, W, 3), got {img.shape}")
    rgb = unit_range(img[..., :3])
    p = as_array(points, "points", (68, 2), finite=True)
    eyes = float(np.linalg.norm(p[36:42].mean(axis=0) - p[42:48].mean(axis=0)))
    if eyes < 1.0:
        raise InputError(f"points: the eyes' centres are {eyes:.2g} px apart; expected a face's marks")
    nose, chin = p[30], p[8]
    centre = nose + 0.55 * (chin - nose)
    half = 1.1 * float(np.linalg.norm(chin - nose))
    h, w = rgb.shape[:2]
    x0, x1 = (int(np.clip(centre[0] + s * half, 0, w)) for s in (-1, 1))
    y0, y1 = (int(np.clip(centre[1] + s * half, 0, h)) for s in (-1, 1))
    crop = rgb[y0:y1, x0:x1]
    if crop.size == 0:
        return 0.0  # the window lies outside the picture: no mouth seen
    r, g = crop[..., 0], crop[..., 1]
    cavity = (
        (r > CAVITY_RED_OVER_GREEN * g) & (crop.max(axis=2) < CAVITY_MAX_BRIGHTNESS) & (r > CAVITY_MIN_RED)
    )
    n, _, stats, _ = cv2.connectedComponentsWithStats(cavity.astype(np.uint8))
    area = int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0
    return float(np.sqrt(area)) / eyes
