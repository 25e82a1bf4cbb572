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
from scipy.linalg import eigh, qr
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
        condition: ratio of largest to smallest kept eigenvalue of the reduced system.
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
    Q, R, _ = qr(P, pivoting=True)
    diag = np.abs(np.diag(R))
    if diag[-1] <= 1e-10 * diag[0]:
        raise DegenerateDataError("the centres are coplanar: the affine part of Eq. (3) is not determined")
    Z = Q[:, 4:]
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
        w, V = eigh(Z.T @ A @ Z)
        keep = np.abs(w) > EIGEN_CUTOFF * np.abs(w).max()
        g = V[:, keep] @ ((V[:, keep].T @ (Z.T @ u)) / w[keep][:, None])
        c = Z @ g
        condition = float(np.abs(w[keep]).max() / np.abs(w[keep]).min())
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
