"""Compiled box-constrained quadratic programme for the tracker's per-frame step:
``min 1/2 x^T G x - h^T x`` subject to ``lo <= x <= hi`` (``G`` positive definite).

A primal active-set method (Nocedal and Wright, *Numerical Optimization*, 2nd ed., Algorithm
16.3, for bounds): the variables at a bound are held there, the others solved for exactly (a
Cholesky factorisation of their block); a step that would leave the box stops at the first
bound it meets, which joins the held set; at the minimiser over the free set, a held variable
whose gradient points into the box is released. From a warm start (the last step's solution,
its active set nearly the right one) it ends in a few factorisations of at most 59 unknowns.
Cyclic coordinate descent (Luo and Tseng 1992) is the fallback should the active set not
settle (degenerate bounds): the first version used it alone and spent 1.6-1.9 ms a step on the
photometric refinement's strongly coupled pose and weights. SciPy's
``lsq_linear(method="bvls")`` solves the same problem in 4.6 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facesynth._numba import numba
from facesynth.typing import F64

__all__ = ["BoxQP", "box_qp", "box_qp_active", "solve_box_qp"]

# Variable states in the active-set kernel.
_FREE, _AT_LO, _AT_HI, _FIXED = 0, 1, 2, 3


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def box_qp(G: F64, h: F64, lo: F64, hi: F64, x: F64, sweeps: int, tol: float) -> int:
    """Cyclic coordinate descent, in place from ``x``; returns the sweeps used (``sweeps`` when
    it did not settle within ``tol``, the largest change of a coordinate in a sweep)."""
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


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def box_qp_active(G: F64, h: F64, lo: F64, hi: F64, x: F64, iterations: int, tol: float) -> int:
    """The active-set method, in place from ``x`` (inside the box); returns the iterations used,
    or -1 when it did not end within ``iterations`` (``x`` is then feasible, not optimal).
    ``tol``: the least gradient (objective units) that releases a held variable."""
    n = x.shape[0]
    state = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if lo[i] == hi[i]:
            state[i] = _FIXED
            x[i] = lo[i]
        elif x[i] <= lo[i]:
            state[i] = _AT_LO
            x[i] = lo[i]
        elif x[i] >= hi[i]:
            state[i] = _AT_HI
            x[i] = hi[i]
    free = np.empty(n, dtype=np.int64)
    for iteration in range(iterations):
        m = 0
        for i in range(n):
            if state[i] == _FREE:
                free[m] = i
                m += 1
        if m > 0:
            A = np.empty((m, m))
            b = np.empty(m)
            for a in range(m):
                i = free[a]
                s = h[i]
                for k in range(n):
                    if state[k] != _FREE:
                        s -= G[i, k] * x[k]
                b[a] = s
                for c in range(m):
                    A[a, c] = G[i, free[c]]
            L = np.linalg.cholesky(A)
            z = np.linalg.solve(L.T, np.linalg.solve(L, b))
            alpha = 1.0
            block = -1
            side = _FREE
            for a in range(m):
                i = free[a]
                d = z[a] - x[i]
                if d < 0.0 and z[a] < lo[i]:
                    step = (lo[i] - x[i]) / d
                    if step < alpha:
                        alpha, block, side = step, i, _AT_LO
                elif d > 0.0 and z[a] > hi[i]:
                    step = (hi[i] - x[i]) / d
                    if step < alpha:
                        alpha, block, side = step, i, _AT_HI
            for a in range(m):
                i = free[a]
                x[i] += alpha * (z[a] - x[i])
            if block >= 0:
                state[block] = side
                x[block] = lo[block] if side == _AT_LO else hi[block]
                continue
        # The minimiser over the free set: release the held variable that most wants to move.
        worst = tol
        release = -1
        for i in range(n):
            if state[i] == _AT_LO or state[i] == _AT_HI:
                g = -h[i]
                for k in range(n):
                    g += G[i, k] * x[k]
                want = -g if state[i] == _AT_LO else g
                if want > worst:
                    worst, release = want, i
        if release < 0:
            return iteration + 1
        state[release] = _FREE
    return -1


@dataclass(frozen=True)
class BoxQP:
    """A minimiser and whether the solve settled (within its iteration cap)."""

    x: F64
    sweeps: int
    settled: bool


def solve_box_qp(
    G: F64, h: F64, lo: F64, hi: F64, start: F64, *, sweeps: int = 2000, tol: float = 1e-9
) -> BoxQP:
    """The minimiser, from ``start`` clipped into the box: the active-set method
    (:func:`box_qp_active`), or coordinate descent (:func:`box_qp`, at most ``sweeps``, ``tol``
    the largest change of a sweep) where the active set does not settle or ``G`` is not
    positive definite on a free block. ``sweeps`` reports the active set's iterations, or the
    descent's sweeps after a fallback."""
    G = np.ascontiguousarray(G, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    x = np.clip(np.array(start, dtype=np.float64), lo, hi)
    # A release threshold on the gradient, relative to the problem's scale.
    scale = max(1.0, float(np.max(np.abs(h), initial=0.0)), float(np.max(np.abs(np.diag(G)), initial=0.0)))
    trial = x.copy()
    try:
        used = int(box_qp_active(G, h, lo, hi, trial, 4 * len(x) + 20, 1e-12 * scale))
    except np.linalg.LinAlgError:
        used = -1
    if used >= 0:
        return BoxQP(x=trial, sweeps=used, settled=True)
    used = int(box_qp(G, h, lo, hi, x, sweeps, tol))
    return BoxQP(x=x, sweeps=used, settled=used < sweeps)
