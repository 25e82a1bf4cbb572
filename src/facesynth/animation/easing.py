"""Cubic Bézier timing curves (§5: "user-controlled timing"), as in CSS ``cubic-bezier``.

The curve runs from (0, 0) to (1, 1) with control points (x1, y1), (x2, y2). Time within a
segment is the x coordinate and progress the y coordinate; with ``x1, x2`` in [0, 1], x grows
monotonically along the curve, so every time has exactly one progress value. y may leave [0, 1]
(overshoot, anticipation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from facesynth.errors import InputError
from facesynth.typing import F64

__all__ = ["EASE", "EASE_IN_OUT", "LINEAR", "Bezier"]


@dataclass(frozen=True)
class Bezier:
    """Timing curve through (0, 0), (x1, y1), (x2, y2), (1, 1)."""

    x1: float
    y1: float
    x2: float
    y2: float

    def __post_init__(self) -> None:
        values = (self.x1, self.y1, self.x2, self.y2)
        if not all(np.isfinite(v) for v in values):
            raise InputError(f"easing: control points must be finite, got {values}")
        if not (0.0 <= self.x1 <= 1.0 and 0.0 <= self.x2 <= 1.0):
            raise InputError(
                f"easing: x1 and x2 must lie in [0, 1] so time runs forward, got {self.x1}, {self.x2}"
            )

    @staticmethod
    def _coord(s: F64, p1: float, p2: float) -> F64:
        out: F64 = 3 * (1 - s) ** 2 * s * p1 + 3 * (1 - s) * s**2 * p2 + s**3
        return out

    def __call__(self, u: ArrayLike) -> F64:
        """Progress at segment times ``u`` in [0, 1] (clamped)."""
        x = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        # x(s) is monotonic: bisection is exact enough in 50 halvings and never diverges.
        lo, hi = np.zeros_like(x), np.ones_like(x)
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            below = self._coord(mid, self.x1, self.x2) < x
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        y = self._coord(0.5 * (lo + hi), self.y1, self.y2)
        # The ends are exact: where x is flat at an end, bisection alone would miss by ~1e-5.
        out: F64 = np.where(x <= 0.0, 0.0, np.where(x >= 1.0, 1.0, y))
        return out

    def to_json(self) -> list[float]:
        return [self.x1, self.y1, self.x2, self.y2]


LINEAR = Bezier(0.0, 0.0, 1.0, 1.0)
EASE = Bezier(0.25, 0.1, 0.25, 1.0)
EASE_IN_OUT = Bezier(0.42, 0.0, 0.58, 1.0)
