"""The outline of a person mask, as line segments (for drawing it over its photograph)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from facesynth.checks import as_array
from facesynth.typing import F64

__all__ = ["mask_outline"]


def mask_outline(mask: NDArray[np.bool_]) -> F64:
    """(S, 4) float64 segments ``x0, y0, x1, y1`` (pixels) along the outer outlines of the
    mask's regions, each closed; empty for an empty mask."""
    m = as_array(mask, "mask", ("H", "W"), dtype=np.bool_)
    contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    parts = []
    for c in contours:
        pts = c.reshape(-1, 2).astype(np.float64)
        if len(pts) >= 2:
            parts.append(np.concatenate([pts, np.roll(pts, -1, axis=0)], axis=1))
    return np.concatenate(parts) if parts else np.zeros((0, 4))
