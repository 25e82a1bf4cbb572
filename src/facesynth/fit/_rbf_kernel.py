"""Compiled evaluation of RBF sums: ``out[j] += sum_i c_i phi(|x_j - p_i|)``, parallel over j.

Evaluating the paper's kernel at 26,719 vertices for 112 centres is 3 million distances and
exponentials; as one numpy expression that costs about 80 ms here (cdist, exp, matmul and their
temporaries), compiled and split over the cores it costs a fraction of that.
"""

from __future__ import annotations

import numpy as np

from facesynth._numba import numba
from facesynth.typing import F64

__all__ = ["KERNEL_CODES", "accumulate"]

KERNEL_CODES = {"paper": 0, "thin_plate": 1, "linear": 2, "cubic": 3, "gaussian": 4}


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def accumulate(points: F64, centres: F64, coeffs: F64, kernel: int, scale: float, out: F64) -> None:
    n = points.shape[0]
    m = centres.shape[0]
    d = coeffs.shape[1]
    inv = 1.0 / scale
    for j in numba.prange(n):
        x0, x1, x2 = points[j, 0], points[j, 1], points[j, 2]
        for i in range(m):
            a = x0 - centres[i, 0]
            b = x1 - centres[i, 1]
            c = x2 - centres[i, 2]
            r2 = a * a + b * b + c * c
            if kernel == 0:
                phi = np.exp(-np.sqrt(r2) * inv)
            elif kernel == 1:
                phi = 0.5 * r2 * np.log(r2) if r2 > 0.0 else 0.0
            elif kernel == 2:
                phi = np.sqrt(r2)
            elif kernel == 3:
                phi = r2 * np.sqrt(r2)
            else:
                phi = np.exp(-r2 * inv * inv)
            for k in range(d):
                out[j, k] += phi * coeffs[i, k]
