"""Small geometric helpers shared by the pipeline stages."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.typing import F64

__all__ = ["Similarity", "cubic_ramp", "planarity", "similarity_align"]


@dataclass(frozen=True)
class Similarity:
    """The similarity transform ``X' = scale * R @ X + t``.

    Attributes:
        scale: positive scale factor.
        R: (3, 3) float64 rotation.
        t: (3,) float64 translation.
    """

    scale: float
    R: F64
    t: F64

    def apply(self, points: ArrayLike) -> F64:
        """Transform (N, 3) points."""
        p = np.asarray(points, dtype=np.float64)
        return self.scale * p @ self.R.T + self.t


def similarity_align(
    source: ArrayLike, target: ArrayLike, *, allow_scale: bool = True, weights: ArrayLike | None = None
) -> Similarity:
    """The least-squares similarity taking ``source`` onto ``target`` (Umeyama, PAMI 1991).

    Minimises ``sum_i w_i |scale R source_i + t - target_i|^2`` over rotations (no reflections).

    Args:
        source, target: (N, 3) corresponding points, N >= 3 and not collinear.
        allow_scale: if False, the scale is fixed to 1 (a rigid fit).
        weights: (N,) non-negative weights ``w_i`` (default all 1).
    Raises:
        InputError: shapes differ or are not (N, 3); weights negative, not finite or all zero.
        DegenerateDataError: fewer than 3 points, or the source points are (nearly) collinear.
    """
    src = as_array(source, "source", ("N", 3))
    dst = as_array(target, "target", src.shape)
    if len(src) < 3:
        raise DegenerateDataError(f"a similarity needs at least 3 point pairs, got {len(src)}")
    if weights is None:
        w = np.full(len(src), 1.0 / len(src))
    else:
        w = as_array(weights, "weights", (len(src),), finite=True)
        if (w < 0).any() or w.sum() <= 0:
            raise InputError("weights: expected non-negative weights, not all zero")
        w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_d
    var_s = float(np.sum(w[:, None] * a * a))
    cov = b.T @ (w[:, None] * a)
    U, S, Vt = np.linalg.svd(cov)
    sv_src = np.linalg.svd(np.sqrt(w)[:, None] * a, compute_uv=False)
    if var_s <= 0 or sv_src[1] <= 1e-9 * sv_src[0]:
        raise DegenerateDataError("the source points are collinear: no unique rotation aligns them")
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1.0
    R = U @ D @ Vt
    scale = float(np.trace(np.diag(S) @ D) / var_s) if allow_scale else 1.0
    t = mu_d - scale * R @ mu_s
    return Similarity(scale=scale, R=R, t=t)


def planarity(points: ArrayLike) -> float:
    """Thickness of a point set relative to its extent: smallest over largest singular value.

    0 for coplanar points; around 0.3 or more for points spread in all three directions.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 4:
        return 0.0
    sv = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    return float(sv[2] / sv[0]) if sv[0] > 0 else 0.0


def cubic_ramp(t: ArrayLike) -> F64:
    """The cubic ramp ``3 t^2 - 2 t^3`` on [0, 1] (0 below, 1 above): smooth at both ends."""
    x = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    out: F64 = x * x * (3.0 - 2.0 * x)
    return out
