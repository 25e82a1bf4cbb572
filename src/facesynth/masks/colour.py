"""How much a pixel's colour looks like the person's rather than the background's.

A person mask is cut at a few pixels' precision, and where the background shows through a thin
gap (between the jaw and the neck, behind an ear) the cut may keep a sliver of it. Inside the
mask, such pixels still have the background's colour. Colour histograms of the mask's inside and
outside (a Bayes classifier with equal priors, the same evidence GrabCut's colour models weigh)
tell the texture how far to trust each pixel: the skin, hair and eyes are common inside and rare
outside; a wall's colour is the other way round.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.geometry import cubic_ramp
from facesynth.typing import F64, B

__all__ = ["BINS", "colour_trust", "person_probability", "person_probability_from"]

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


def _codes(image: NDArray[np.floating], bins: int) -> NDArray[np.int64]:
    q = np.clip((np.asarray(image, dtype=np.float64) * bins).astype(np.int64), 0, bins - 1)
    code: NDArray[np.int64] = (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]
    return code


def _check(image: NDArray[np.floating], mask: NDArray[np.bool_], name: str) -> tuple[NDArray[np.floating], B]:
    img = np.asarray(image)
    m = np.asarray(mask, dtype=bool)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{name}image: expected shape (H, W, 3), got {img.shape}")
    if m.shape != img.shape[:2]:
        raise InputError(f"{name}mask: expected shape {img.shape[:2]}, got {m.shape}")
    return img, m


def _check_bins(bins: int) -> None:
    if not (isinstance(bins, int) and 2 <= bins <= 64):
        raise InputError(f"bins: expected 2..64 bins per channel, got {bins!r}")


def _lookup(pairs: Sequence[tuple[NDArray[np.floating], B]], bins: int) -> F64 | None:
    """``P(person | colour)`` per colour bin from (image, person mask) pairs (equal priors, one
    count added to every bin); None when they hold no person or no background."""
    n = bins**3
    inside = np.ones(n)
    outside = np.ones(n)
    for img, m in pairs:
        code = _codes(img, bins)
        inside += np.bincount(code[m], minlength=n)
        outside += np.bincount(code[~m], minlength=n)
    if inside.sum() == n or outside.sum() == n:
        return None
    p_in = inside / inside.sum()
    p_out = outside / outside.sum()
    out: F64 = p_in / (p_in + p_out)
    return out


def person_probability(image: NDArray[np.floating], mask: NDArray[np.bool_], bins: int = BINS) -> F64:
    """(H, W) ``P(person | colour)`` for each pixel of ``image`` (H, W, 3) in [0, 1], from the
    colour histograms of the person ``mask`` (H, W) bool and of its complement, each normalised
    to its own area (equal priors) and with one count added to every bin (an empty bin is not
    certainty). 0.5 where the mask is all person or all background.

    Raises:
        InputError: shapes that disagree, a bin count outside 2..64.
    """
    img, m = _check(image, mask, "")
    _check_bins(bins)
    return person_probability_from(img, [(img, m)], bins)


def person_probability_from(
    image: NDArray[np.floating],
    references: Sequence[tuple[NDArray[np.floating], NDArray[np.bool_]]],
    bins: int = BINS,
) -> F64:
    """(H, W) ``P(person | colour)`` for each pixel of ``image`` (H, W, 3) in [0, 1], from the
    colour histograms of other photographs of the person against the same background
    (``references``: (image, person mask) pairs), as :func:`person_probability` does from one.
    0.5 everywhere when they hold no person or no background.

    Raises:
        InputError: shapes that disagree, a bin count outside 2..64.
    """
    _check_bins(bins)
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"image: expected shape (H, W, 3), got {img.shape}")
    pairs = [_check(i, m, f"references[{k}]: ") for k, (i, m) in enumerate(references)]
    table = _lookup(pairs, bins)
    if table is None:
        return np.full(img.shape[:2], 0.5)
    prob: F64 = table[_codes(img, bins)]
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
