"""Compiled box-constrained quadratic programme for the tracker's per-frame step:
``min 1/2 x^T G x - h^T x`` subject to ``lo <= x <= hi``, by cyclic coordinate descent from a
warm start (each coordinate minimised exactly and clipped; Luo and Tseng 1992 for its
convergence on a positive definite ``G``). SciPy's ``lsq_linear(method="bvls")`` solves the
same problem in 4.6 ms (59 unknowns, its active set changing a few times from the zero start);
here it takes tens of microseconds from the last frame's solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facesynth._numba import numba
from facesynth.typing import F64

__all__ = ["BoxQP", "box_qp", "solve_box_qp"]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def box_qp(G: F64, h: F64, lo: F64, hi: F64, x: F64, sweeps: int, tol: float) -> int:
    """Minimise in place from ``x``; returns the sweeps used (``sweeps`` when it did not
    settle within ``tol``, the largest change of a coordinate in a sweep)."""
    n = x.shape[0]
    g = G @ x - h
    for sweep in range(sweeps):
        change = 0.0
        for i in range(n):
            gii = G[i, i]
            if gii <= 0.0:
                continue
            new = x[i] - g[i] / gii
            if new < lo[i]:
                new = lo[i]
            elif new > hi[i]:
                new = hi[i]
            d = new - x[i]
            if d != 0.0:
                x[i] = new
                for k in range(n):
                    g[k] += d * G[k, i]
                if abs(d) > change:
                    change = abs(d)
        if change < tol:
            return sweep + 1
    return sweeps


@dataclass(frozen=True)
class BoxQP:
    """A minimiser and whether coordinate descent settled (``sweeps`` below the cap)."""

    x: F64
    sweeps: int
    settled: bool


def solve_box_qp(
    G: F64, h: F64, lo: F64, hi: F64, start: F64, *, sweeps: int = 2000, tol: float = 1e-9
) -> BoxQP:
    """The minimiser (see :func:`box_qp`), from ``start`` clipped into the box."""
    x = np.clip(np.array(start, dtype=np.float64), lo, hi)
    used = int(box_qp(np.ascontiguousarray(G), np.ascontiguousarray(h), lo, hi, x, sweeps, tol))
    return BoxQP(x=x, sweeps=used, settled=used < sweeps)
