"""Normalised cross-correlation search for corresponding points between two images.

Used twice: to make automatically detected landmarks consistent across the views of one
expression (a detector places each view's points independently, and biases them toward a
frontal face), and to carry the annotations of one expression over to another (§5 of the paper:
"we use correlation to find the corresponding points" around their old positions).

For each point a square patch around its position in the reference image is compared, by the
zero-mean normalised cross-correlation (OpenCV's ``TM_CCOEFF_NORMED``), with every position
within a search radius of a guess in the other image; the best position is refined to a
fraction of a pixel by fitting a parabola through the correlation peak and its neighbours. The
peak value is the match's confidence: 1 for identical patches, near 0 for unrelated ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations
from facesynth.errors import InputError
from facesynth.images import load_image
from facesynth.typing import F32, F64

__all__ = ["MIN_PATCH_STD", "PointMatches", "load_grays", "match_points", "to_gray"]

# A reference patch whose grey levels vary less than this (standard deviation, on a 0..1 scale)
# is featureless (a cheek, a wall): its correlation peak says nothing, so it is not matched.
MIN_PATCH_STD = 0.01


@dataclass(frozen=True)
class PointMatches:
    """Result of :func:`match_points` for N points.

    Attributes:
        xy: (N, 2) float64 best positions in the searched image (the guess where unmatched).
        score: (N,) float64 correlation peak in [-1, 1]; -1 where the point was not matched
            (patch or search window leaves an image, or a featureless reference patch).
        matched: (N,) bool, ``score > -1``.
    """

    xy: F64
    score: F64

    @property
    def matched(self) -> NDArray[np.bool_]:
        return self.score > -1.0


def load_grays(
    annotations: Annotations, *, where: str = "annotations", error: type[InputError] = InputError
) -> dict[str, F32]:
    """image name -> (H, W) float32 luminance of every photograph ``annotations`` lists, for
    correlation matching; ``error`` (naming ``where`` and the image) when one has no file path."""
    grays = {}
    for name in annotations.images:
        path = annotations.image_path(name)
        if path is None:
            raise error(f"{where}: image {name!r} has no file path")
        grays[name] = to_gray(load_image(path))
    return grays


def to_gray(image: NDArray[np.floating] | NDArray[np.uint8]) -> F32:
    """(H, W) float32 luminance in [0, 1] of an (H, W, 3) RGB image (float in [0, 1] or uint8)."""
    a = np.asarray(image)
    if a.ndim == 2:
        g = a.astype(np.float32)
    elif a.ndim == 3 and a.shape[2] == 3:
        g = a.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    else:
        raise InputError(f"image: expected (H, W) or (H, W, 3), got shape {a.shape}")
    if a.dtype == np.uint8:
        g /= 255.0
    return np.ascontiguousarray(g)


def _parabola(a: float, b: float, c: float) -> float:
    d = a - 2.0 * b + c
    return 0.0 if d >= 0 else float(np.clip(0.5 * (a - c) / d, -0.5, 0.5))


def match_points(
    reference: F32,
    reference_xy: F64,
    image: F32,
    guess_xy: F64,
    *,
    half_size: int = 10,
    search_px: int = 12,
) -> PointMatches:
    """Find each reference point in ``image`` by correlation, near its guess.

    Args:
        reference, image: (H, W) float32 grey images (:func:`to_gray`).
        reference_xy: (N, 2) positions in ``reference``, pixels.
        guess_xy: (N, 2) where to centre each search in ``image``.
        half_size: the patch is ``2 * half_size + 1`` pixels square.
        search_px: positions up to this far from the guess (each axis) are tried.
    """
    ref_xy = np.asarray(reference_xy, dtype=np.float64)
    guess = np.asarray(guess_xy, dtype=np.float64)
    if ref_xy.ndim != 2 or ref_xy.shape[1] != 2 or guess.shape != ref_xy.shape:
        raise InputError(
            f"reference_xy, guess_xy: expected two (N, 2) arrays, got {ref_xy.shape} and {guess.shape}"
        )
    if half_size < 2 or search_px < 1:
        raise InputError(f"half_size >= 2 and search_px >= 1 expected, got {half_size}, {search_px}")
    n = len(ref_xy)
    out = guess.copy()
    score = np.full(n, -1.0)
    hr, wr = reference.shape[:2]
    hi, wi = image.shape[:2]
    r, s = half_size, search_px
    for k in range(n):
        if not (np.all(np.isfinite(ref_xy[k])) and np.all(np.isfinite(guess[k]))):
            continue
        x, y = (int(v) for v in np.round(ref_xy[k]))
        u, v = (int(c) for c in np.round(guess[k]))
        if not (r <= x < wr - r and r <= y < hr - r and r + s <= u < wi - r - s and r + s <= v < hi - r - s):
            continue
        patch = reference[y - r : y + r + 1, x - r : x + r + 1]
        if float(patch.std()) < MIN_PATCH_STD:
            continue
        window = image[v - r - s : v + r + s + 1, u - r - s : u + r + s + 1]
        corr = cv2.matchTemplate(window, patch, cv2.TM_CCOEFF_NORMED)
        _, peak, _, (dx, dy) = cv2.minMaxLoc(corr)
        ox = _parabola(corr[dy, dx - 1], corr[dy, dx], corr[dy, dx + 1]) if 0 < dx < 2 * s else 0.0
        oy = _parabola(corr[dy - 1, dx], corr[dy, dx], corr[dy + 1, dx]) if 0 < dy < 2 * s else 0.0
        # The patch was cut at the rounded reference position: carry its fractional part over.
        frac = ref_xy[k] - (x, y)
        out[k] = (u - s + dx + ox + frac[0], v - s + dy + oy + frac[1])
        score[k] = float(peak) if np.isfinite(peak) else -1.0
    return PointMatches(xy=out, score=score)
