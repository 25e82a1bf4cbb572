"""Compiled blend evaluation: ``x_v = sum_e W[e, v] x_{e, v}``, parallel over vertices."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba

__all__ = ["blend"]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def blend(weights: NDArray[np.float64], stacked: NDArray[np.float64]) -> NDArray[np.float64]:
    E, V, C = stacked.shape
    out = np.zeros((V, C))
    for v in numba.prange(V):
        for e in range(E):
            w = weights[e, v]
            if w != 0.0:
                for c in range(C):
                    out[v, c] += w * stacked[e, v, c]
    return out
