"""How much a pixel's colour looks like the person's rather than the background's.

A person mask is cut at a few pixels' precision, and where the background shows through a thin
gap (between the jaw and the neck, behind an ear) the cut may keep a sliver of it. Inside the
mask, such pixels still have the background's colour. Colour histograms of the mask's inside and
outside (a Bayes classifier with equal priors, the same evidence GrabCut's colour models weigh)
tell the texture how far to trust each pixel: the skin, hair and eyes are common inside and rare
outside; a wall's colour is the other way round.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.geometry import cubic_ramp
from facesynth.typing import F64

__all__ = ["BINS", "colour_trust", "person_probability"]

# Histogram bins per colour channel.
BINS = 16
# The probability map is smoothed by this Gaussian (pixels): a sliver of wall is a patch of
# low probability, a highlight on the skin a speckle.
SMOOTH_PX = 3.0
# Only this close to the mask's outline (a fraction of the photograph's longer side) is a pixel's
# colour doubted: deeper inside, the mask is the face's own (a highlight on the cheek can have the
# wall's colour and is still the cheek).
OUTLINE_BAND = 0.04
# Below this smoothed probability a pixel near the outline is not trusted at all; above
# 0.5 fully.
DOUBT_BELOW = 0.15


def person_probability(image: NDArray[np.floating], mask: NDArray[np.bool_], bins: int = BINS) -> F64:
    """(H, W) ``P(person | colour)`` for each pixel of ``image`` (H, W, 3) in [0, 1], from the
    colour histograms of the person ``mask`` (H, W) bool and of its complement, each normalised
    to its own area (equal priors) and with one count added to every bin (an empty bin is not
    certainty). 0.5 where the mask is all person or all background.

    Raises:
        InputError: shapes that disagree, a bin count outside 2..64.
    """
    img = np.asarray(image)
    m = np.asarray(mask, dtype=bool)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"image: expected shape (H, W, 3), got {img.shape}")
    if m.shape != img.shape[:2]:
        raise InputError(f"mask: expected shape {img.shape[:2]}, got {m.shape}")
    if not (isinstance(bins, int) and 2 <= bins <= 64):
        raise InputError(f"bins: expected 2..64 bins per channel, got {bins!r}")
    if m.all() or not m.any():
        return np.full(m.shape, 0.5)
    q = np.clip((np.asarray(img, dtype=np.float64) * bins).astype(np.int64), 0, bins - 1)
    code = (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]
    n = bins**3
    inside = np.bincount(code[m], minlength=n) + 1.0
    outside = np.bincount(code[~m], minlength=n) + 1.0
    p_in = inside / inside.sum()
    p_out = outside / outside.sum()
    prob: F64 = (p_in / (p_in + p_out))[code]
    return prob


def colour_trust(image: NDArray[np.floating], mask: NDArray[np.bool_]) -> F64:
    """(H, W) weight in [0, 1] of each pixel of a photograph's person ``mask`` for its texture:
    0 outside the mask and where, near its outline (within half of :data:`OUTLINE_BAND`, fading
    out over the other half), the pixel's colour is
    the background's (:func:`person_probability`, smoothed over :data:`SMOOTH_PX`, ramping from
    :data:`DOUBT_BELOW` to 0.5); 1 elsewhere inside.

    Raises:
        InputError: shapes that disagree.
    """
    import cv2
    from scipy.ndimage import distance_transform_edt

    m = np.asarray(mask, dtype=bool)
    prob = person_probability(image, m)
    smooth = cv2.GaussianBlur(np.ascontiguousarray(prob, dtype=np.float64), (0, 0), SMOOTH_PX)
    # Fully doubted over the band's inner half, the doubt fading out over its outer half.
    half = 0.5 * OUTLINE_BAND * max(m.shape)
    near = 1.0 - cubic_ramp((distance_transform_edt(m) - half) / half)
    doubt = 1.0 - cubic_ramp((smooth - DOUBT_BELOW) / (0.5 - DOUBT_BELOW))
    out: F64 = np.where(m, 1.0 - doubt * near, 0.0)
    return out
