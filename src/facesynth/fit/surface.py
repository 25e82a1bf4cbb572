"""Distances to a triangle mesh and similarity ICP, for measuring fits against real scans."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from facesynth.checks import as_array
from facesynth.geometry import Similarity, similarity_align
from facesynth.typing import F64

__all__ = ["SurfaceMatch", "closest_points_on_mesh", "icp_similarity"]

# Triangles examined per query point: the nearest ones by centroid.
CANDIDATES = 16


@dataclass(frozen=True)
class SurfaceMatch:
    """Closest surface points.

    Attributes:
        points: (N, 3) float64 closest point on the mesh to each query.
        distances: (N,) float64 their distances.
        triangles: (N,) int64 the triangle each lies on.
    """

    points: F64
    distances: F64
    triangles: NDArray[np.int64]


def _closest_on_triangles(p: F64, a: F64, b: F64, c: F64) -> F64:
    """Closest point of triangles (a, b, c) to points p, all (..., 3) (Ericson, RTCD §5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.sum(ab * ap, -1)
    d2 = np.sum(ac * ap, -1)
    bp = p - b
    d3 = np.sum(ab * bp, -1)
    d4 = np.sum(ac * bp, -1)
    cp = p - c
    d5 = np.sum(ab * cp, -1)
    d6 = np.sum(ac * cp, -1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v_in, w_in = vb * denom, vc * denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    out = a + v_in[..., None] * ab + w_in[..., None] * ac
    # Regions, from the last to the first so the first true one wins.
    cases = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[..., None] * (c - b)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[..., None] * ac),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[..., None] * ab),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d1 <= 0) & (d2 <= 0), a),
    ]
    for mask, value in cases:
        out = np.where(mask[..., None], value, out)
    return out  # type: ignore[no-any-return]


def closest_points_on_mesh(points: ArrayLike, vertices: ArrayLike, triangles: ArrayLike) -> SurfaceMatch:
    """Closest points on a triangle mesh, exact among each point's nearest triangles by centroid.

    Accurate when triangles are small compared with their distance to their neighbours' far
    corners, as for a scan; checks the :data:`CANDIDATES` triangles with the nearest centroids.
    """
    p = as_array(points, "points", ("N", 3))
    v = np.asarray(vertices, dtype=np.float64)
    t = as_array(triangles, "triangles", ("T", 3), dtype=np.int64)
    centroids = v[t].mean(axis=1)
    k = min(CANDIDATES, len(t))
    _, cand = cKDTree(centroids).query(p, k=k)
    cand = np.asarray(cand).reshape(len(p), k)
    a, b, c = (v[t[cand, j]] for j in range(3))
    q = _closest_on_triangles(p[:, None, :], a, b, c)
    d = np.linalg.norm(q - p[:, None, :], axis=-1)
    best = np.argmin(d, axis=1)
    rows = np.arange(len(p))
    return SurfaceMatch(points=q[rows, best], distances=d[rows, best], triangles=cand[rows, best])


def icp_similarity(
    source: ArrayLike,
    vertices: ArrayLike,
    triangles: ArrayLike,
    initial: Similarity,
    *,
    iterations: int = 40,
    keep: float = 0.9,
) -> Similarity:
    """Similarity ICP: align ``source`` points onto a mesh surface, starting from ``initial``.

    Each iteration matches every transformed source point to its closest surface point, keeps
    the ``keep`` fraction with the smallest distances (so holes and parts the other shape lacks
    do not pull), and re-fits the similarity (Umeyama) from the original points to the matches.
    """
    src = np.asarray(source, dtype=np.float64)
    sim = initial
    for _ in range(iterations):
        match = closest_points_on_mesh(sim.apply(src), vertices, triangles)
        cut = np.quantile(match.distances, keep)
        sel = match.distances <= cut
        sim = similarity_align(src[sel], match.points[sel])
    return sim
