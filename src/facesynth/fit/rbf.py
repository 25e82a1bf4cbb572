"""Scattered-data interpolation with radial basis functions (§2.2, Eq. 3).

``f(p) = sum_i c_i phi(|p - p_i|) + M p + t`` with the side conditions ``sum_i c_i = 0`` and
``sum_i c_i p_i^T = 0``. The default kernel is the paper's ``phi(r) = exp(-r / 64 in)``.

**Conditioning.** At face scale (r below 30 cm) the paper's kernel is within 17 % of 1: its
matrix is nearly rank one and a direct solve of the bordered system loses most digits. The
solve here eliminates the side conditions first (null-space method): with ``P = [p_i, 1]`` and
``Z`` an orthonormal basis of the null space of ``P^T``, ``c = Z g`` where
``(Z^T (Phi + lam I) Z) g = Z^T u``. ``Z^T Phi Z`` removes the kernel's constant and linear
parts, which the affine term represents exactly, and is well conditioned for every kernel here
(strictly or conditionally positive definite of order <= 2; symmetric eigendecomposition with a
relative cutoff guards the rest). Then ``[M t]`` comes from ``P a = u - (Phi + lam I) c``.

Coincident centres (ICT has 773 pairs of vertices at one position) make ``Phi`` singular; they
are merged first, their displacements averaged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import cho_factor, cho_solve, eigh, qr
from scipy.linalg.lapack import dpocon
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit import _rbf_kernel
from facesynth.typing import F64

__all__ = [
    "KERNELS",
    "PAPER_KERNEL_SCALE_CM",
    "KernelName",
    "RBFInterpolant",
    "fit_rbf",
    "merge_coincident",
]

KernelName = Literal["paper", "thin_plate", "linear", "cubic", "gaussian"]

# The paper's 64 inches, in template units (cm).
PAPER_KERNEL_SCALE_CM = 64 * 2.54
# Default width of the Gaussian kernel, in median nearest-neighbour spacings of the centres: a
# fixed width is either too narrow for 13 points or hopelessly ill-conditioned for 300.
GAUSSIAN_SPACINGS = 2.0
# Centres closer than this (cm) are one centre.
MERGE_TOLERANCE_CM = 1e-6
# Eigenvalues below this fraction of the largest are treated as zero.
EIGEN_CUTOFF = 1e-13
# Cholesky solves the reduced system when its estimated condition is this far inside the
# cutoff (the estimate can be low by a small factor).
CHOLESKY_MARGIN = 100.0


def _paper(r: F64, scale: float) -> F64:
    out: F64 = np.exp(-r / scale)
    return out


def _thin_plate(r: F64, scale: float) -> F64:
    with np.errstate(divide="ignore", invalid="ignore"):
        out: F64 = np.where(r > 0, r * r * np.log(np.where(r > 0, r, 1.0)), 0.0)
    return out


def _linear(r: F64, scale: float) -> F64:
    return r


def _cubic(r: F64, scale: float) -> F64:
    out: F64 = r**3
    return out


def _gaussian(r: F64, scale: float) -> F64:
    out: F64 = np.exp(-((r / scale) ** 2))
    return out


KERNELS: dict[str, Callable[[F64, float], F64]] = {
    "paper": _paper,
    "thin_plate": _thin_plate,
    "linear": _linear,
    "cubic": _cubic,
    "gaussian": _gaussian,
}


@dataclass(frozen=True, eq=False)
class RBFInterpolant:
    """A fitted interpolant ``f(p) = sum_i c_i phi(|p - p_i|) + M p + t`` (Eq. 3).

    Attributes:
        kernel: kernel name (see :data:`KERNELS`).
        scale: the kernel's length scale (cm) where it has one (``paper``, ``gaussian``).
        centres: (n, 3) float64 merged centres ``p_i``.
        coefficients: (n, d) float64 ``c_i``.
        M: (d, 3) float64 linear part; t: (d,) float64 offset.
        smoothing: the ``lam`` the system was solved with.
        condition: the reduced system's condition number: the ratio of its largest to smallest
            kept eigenvalue, or, where Cholesky solved it, LAPACK's estimate of its 1-norm
            condition (an upper bound of the former, up to the estimate's error).
        merged: number of input centres merged into another.
    """

    kernel: KernelName
    scale: float
    centres: F64
    coefficients: F64
    M: F64
    t: F64
    smoothing: float
    condition: float
    merged: int

    def __call__(self, points: ArrayLike) -> F64:
        """Evaluate at (N, 3) points; returns (N, d). Compiled and parallel over points."""
        p = as_array(points, "points", ("N", 3), contiguous=True)
        out: F64 = p @ self.M.T + self.t
        _rbf_kernel.accumulate(
            p,
            np.ascontiguousarray(self.centres),
            np.ascontiguousarray(self.coefficients),
            _rbf_kernel.KERNEL_CODES[self.kernel],
            self.scale,
            out,
        )
        return out


def merge_coincident(
    centres: F64, values: F64, tolerance: float = MERGE_TOLERANCE_CM
) -> tuple[F64, F64, int]:
    """Merge centres closer than ``tolerance``, averaging their values.

    Returns:
        (merged centres (m, 3), merged values (m, d), number of centres removed).
    """
    tree = cKDTree(centres)
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    if len(pairs) == 0:
        return centres, values, 0
    # Union of each connected group of coincident centres, via the smallest index.
    parent = np.arange(len(centres))
    for a, b in sorted(map(tuple, pairs)):
        ra, rb = parent[a], parent[b]
        while parent[ra] != ra:
            ra = parent[ra]
        while parent[rb] != rb:
            rb = parent[rb]
        parent[max(ra, rb)] = min(ra, rb)
    for j in range(len(parent)):
        r = j
        while parent[r] != r:
            r = parent[r]
        parent[j] = r
    roots, inverse = np.unique(parent, return_inverse=True)
    counts = np.bincount(inverse)
    merged_values = np.zeros((len(roots), values.shape[1]))
    np.add.at(merged_values, inverse, values)
    merged_values /= counts[:, None]
    return centres[roots], merged_values, len(centres) - len(roots)


class _Reflectors:
    """The four Householder reflectors ``H_1 .. H_4`` of the QR factorisation of the centres'
    affine basis ``P = [p 1]`` (LAPACK's compact form): ``Q = H_1 H_2 H_3 H_4`` and ``Z``, its
    last ``n - 4`` columns, spans the coefficients ``c`` with ``P^T c = 0`` (Eq. 3's side
    condition). Applied one reflector at a time, ``Z^T A Z`` costs O(n^2), not the O(n^3) of
    forming ``Q`` and multiplying: 0.3 s against 0.7 s at 2000 centres."""

    def __init__(self, householder: F64, tau: F64) -> None:
        n = householder.shape[0]
        self.v = np.zeros((len(tau), n))
        for i in range(len(tau)):
            self.v[i, i] = 1.0
            self.v[i, i + 1 :] = householder[i + 1 :, i]
        self.tau = np.asarray(tau, dtype=np.float64)

    def _apply(self, x: F64, i: int) -> F64:
        v = self.v[i]
        out: F64 = x - self.tau[i] * np.outer(v, v @ x)
        return out

    def project_matrix(self, A: F64) -> F64:
        """``Z^T A Z`` of a symmetric (n, n) ``A``."""
        B = np.array(A, dtype=np.float64)
        for i in range(len(self.tau)):
            v, t = self.v[i], self.tau[i]
            Bv = B @ v
            # H B H with H = I - t v v^T, as two rank-one updates (B symmetric).
            w = t * Bv - 0.5 * t * t * float(v @ Bv) * v
            B -= np.outer(v, w)
            B -= np.outer(w, v)
        out: F64 = B[len(self.tau) :, len(self.tau) :]
        return out

    def project(self, u: F64) -> F64:
        """``Z^T u`` of (n, d) ``u``."""
        x = np.asarray(u, dtype=np.float64)
        for i in range(len(self.tau)):
            x = self._apply(x, i)
        out: F64 = x[len(self.tau) :]
        return out

    def lift(self, g: F64) -> F64:
        """``Z g`` of (n - 4, d) ``g``."""
        x = np.vstack([np.zeros((len(self.tau), g.shape[1])), g])
        for i in reversed(range(len(self.tau))):
            x = self._apply(x, i)
        return x


def _definite_solve(M: F64, b: F64) -> tuple[F64, float] | None:
    """``M^-1 b`` by Cholesky when the reduced system ``M`` is definite (positive, or negative
    as for the linear kernel) and far enough from singular that the eigen-solution would keep
    every eigenvalue (its 1-norm condition, LAPACK's estimate, bounds the 2-norm one): then
    both give the same coefficients, and Cholesky takes 1/15 of the time. None otherwise (the
    caller truncates the eigenvalues)."""
    sign = 1.0 if float(np.mean(np.diag(M))) > 0 else -1.0
    S = sign * M
    try:
        factor = cho_factor(S, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    rcond, info = dpocon(factor[0], float(np.abs(S).sum(axis=0).max()), uplo="L")
    if info != 0 or not rcond > CHOLESKY_MARGIN * EIGEN_CUTOFF:
        return None
    g: F64 = sign * cho_solve(factor, b, check_finite=False)
    return g, float(1.0 / rcond)


def fit_rbf(
    centres: ArrayLike,
    values: ArrayLike,
    *,
    kernel: KernelName = "paper",
    smoothing: float = 0.0,
    scale: float | None = None,
) -> RBFInterpolant:
    """Fit Eq. (3) to values (displacements) at centres.

    Args:
        centres: (n, 3) positions ``p_i`` (template coordinates, cm).
        values: (n, d) values at the centres (``d = 3`` for displacements).
        kernel: ``"paper"`` (``exp(-r / 64 in)``), ``"thin_plate"`` (``r^2 log r``), ``"linear"``
            (``r``), ``"cubic"`` (``r^3``) or ``"gaussian"`` (``exp(-(r / scale)^2)``).
        smoothing: ``lam >= 0`` added to the kernel matrix's diagonal; 0 interpolates exactly,
            larger values trade fidelity at noisy centres for smoothness.
        scale: length scale (cm) of the ``paper`` kernel (default 64 in) or the ``gaussian``
            one (default :data:`GAUSSIAN_SPACINGS` median nearest-neighbour spacings).

    Raises:
        InputError: shapes, a negative smoothing, an unknown kernel, non-finite input.
        DegenerateDataError: fewer than 4 distinct centres, or all of them coplanar (the affine
            part is then not determined).
    """
    if kernel not in get_args(KernelName):
        raise InputError(f"kernel: expected one of {get_args(KernelName)}, got {kernel!r}")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise InputError(f"smoothing: expected a non-negative number, got {smoothing}")
    p = np.asarray(centres, dtype=np.float64)
    u = np.asarray(values, dtype=np.float64)
    if u.ndim == 1:
        u = u[:, None]
    if p.ndim != 2 or p.shape[1] != 3 or u.ndim != 2 or len(u) != len(p):
        raise InputError(f"centres (n, 3) and values (n, d) expected, got {p.shape} and {u.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(u))):
        raise InputError("centres and values must be finite")
    p, u, merged = merge_coincident(p, u)
    n = len(p)
    if n < 4:
        raise DegenerateDataError(f"an affine RBF needs at least 4 distinct centres, got {n}")
    P = np.hstack([p, np.ones((n, 1))])
    (householder, tau), R, _ = qr(P, pivoting=True, mode="raw")
    diag = np.abs(np.diag(R))
    if diag[-1] <= 1e-10 * diag[0]:
        raise DegenerateDataError("the centres are coplanar: the affine part of Eq. (3) is not determined")
    reflect = _Reflectors(np.asarray(householder, np.float64), np.asarray(tau, np.float64))
    if scale is None:
        if kernel == "gaussian":
            spacing = np.asarray(cKDTree(p).query(p, k=2)[0])
            scale = GAUSSIAN_SPACINGS * float(np.median(spacing[:, 1]))
        else:
            scale = PAPER_KERNEL_SCALE_CM
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"scale: expected a positive length, got {scale}")
    A = KERNELS[kernel](cdist(p, p), scale)
    if smoothing:
        A = A + smoothing * np.eye(n)
    if n == 4:
        c = np.zeros_like(u)
        condition = 1.0
    else:
        M = reflect.project_matrix(A)
        b = reflect.project(u)
        solved = _definite_solve(M, b)
        if solved is not None:
            g, condition = solved
        else:
            # Divide and conquer ("evd"): the same eigenpairs as the default, 20 % sooner.
            w, V = eigh(M, driver="evd")
            keep = np.abs(w) > EIGEN_CUTOFF * np.abs(w).max()
            g = V[:, keep] @ ((V[:, keep].T @ b) / w[keep][:, None])
            condition = float(np.abs(w[keep]).max() / np.abs(w[keep]).min())
        c = reflect.lift(g)
    affine, *_ = np.linalg.lstsq(P, u - A @ c, rcond=None)  # (4, d)
    return RBFInterpolant(
        kernel=kernel,
        scale=float(scale),
        centres=p,
        coefficients=c,
        M=np.asarray(affine[:3].T, dtype=np.float64).copy(),
        t=np.asarray(affine[3], dtype=np.float64).copy(),
        smoothing=float(smoothing),
        condition=condition,
        merged=merged,
    )
