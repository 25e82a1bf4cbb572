"""Compiled z-buffer triangle rasterization.

Screen-space triangles (pixel coordinates, pixel centres at integers) with per-vertex inverse
depth ``w = 1 / z``; each pixel centre inside a triangle gets the nearest triangle's id, its depth
``1 / (sum lambda_i w_i)`` and perspective-correct barycentrics ``b_i = lambda_i w_i / sum(...)``.
The image is split into horizontal bands processed in parallel, each owning its rows, so the
z-buffer needs no locks.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.typing import F64

__all__ = ["rasterize_new", "rasterize_screen"]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def rasterize_screen(
    xy: F64,
    w: F64,
    triangles: NDArray[np.int64],
    width: int,
    height: int,
    cull: int,
    winv: F64,
    tri_id: NDArray[np.int32],
    bary: NDArray[np.float32],
    bands: int,
) -> None:
    """Fill ``winv`` (H, W; inverse depth, 0 where empty: pass zeros), ``tri_id`` (H, W; -1
    empty) and ``bary`` (H, W, 3).

    Args:
        xy: (V, 2) screen positions; w: (V,) inverse depths (> 0 in front; <= 0 culls the
            triangle: no near-plane clipping).
        triangles: (T, 3) vertex ids.
        cull: 1 drops triangles of negative signed area ``(x1-x0)(y2-y0) - (x2-x0)(y1-y0)``,
            -1 those of positive area, 0 keeps both.
        bands: horizontal bands processed in parallel. Two per thread balance a face in
            mid-frame and keep each band's pass over all triangles cheap (4 measured fastest on
            a 2-core machine: 37 ms against 45 ms with 16).
    """
    T = triangles.shape[0]
    band_h = (height + bands - 1) // bands
    for band in numba.prange(bands):
        y_lo = band * band_h
        y_hi = min(height, y_lo + band_h)
        if y_lo >= y_hi:
            continue
        for t in range(T):
            i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            w0, w1, w2 = w[i0], w[i1], w[i2]
            if w0 <= 0.0 or w1 <= 0.0 or w2 <= 0.0:
                continue
            x0, y0 = xy[i0, 0], xy[i0, 1]
            x1, y1 = xy[i1, 0], xy[i1, 1]
            x2, y2 = xy[i2, 0], xy[i2, 1]
            area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
            if area == 0.0 or not np.isfinite(area):
                continue
            if (cull == 1 and area < 0.0) or (cull == -1 and area > 0.0):
                continue
            ymin = max(y_lo, int(np.ceil(min(y0, y1, y2))))
            ymax = min(y_hi - 1, int(np.floor(max(y0, y1, y2))))
            if ymin > ymax:
                continue
            xmin = max(0, int(np.ceil(min(x0, x1, x2))))
            xmax = min(width - 1, int(np.floor(max(x0, x1, x2))))
            if xmin > xmax:
                continue
            inv_area = 1.0 / area
            # Edge functions as affine functions of the pixel centre: l_k = a_k x + b_k y + c_k.
            a0 = (y1 - y2) * inv_area
            b0 = (x2 - x1) * inv_area
            c0 = (x1 * y2 - x2 * y1) * inv_area
            a1 = (y2 - y0) * inv_area
            b1 = (x0 - x2) * inv_area
            c1 = (x2 * y0 - x0 * y2) * inv_area
            for py in range(ymin, ymax + 1):
                fy = float(py)
                l0 = a0 * xmin + b0 * fy + c0
                l1 = a1 * xmin + b1 * fy + c1
                for px in range(xmin, xmax + 1):
                    l2 = 1.0 - l0 - l1
                    if l0 >= 0.0 and l1 >= 0.0 and l2 >= 0.0:
                        wi = l0 * w0 + l1 * w1 + l2 * w2
                        if wi > winv[py, px]:
                            winv[py, px] = wi
                            tri_id[py, px] = t
                            z = 1.0 / wi
                            bary[py, px, 0] = l0 * w0 * z
                            bary[py, px, 1] = l1 * w1 * z
                            bary[py, px, 2] = l2 * w2 * z
                    l0 += a0
                    l1 += a1


@numba.njit(cache=True, parallel=True, error_model="numpy")
def rasterize_new(
    xy: F64, w: F64, triangles: NDArray[np.int64], width: int, height: int, cull: int, bands: int
) -> tuple[F64, NDArray[np.int32], NDArray[np.float32]]:
    """:func:`rasterize_screen` on fresh buffers; returns (depth (+inf empty), tri_id, bary).

    Buffers are allocated and initialised here, in parallel, so their pages are first touched by
    the threads that use them (a plain ``np.full`` of the ~24 MB at 1024² costs more than the
    rasterization itself on a small machine).
    """
    winv = np.empty((height, width))
    tri_id = np.empty((height, width), dtype=np.int32)
    bary = np.empty((height, width, 3), dtype=np.float32)
    for y in numba.prange(height):
        for x in range(width):
            winv[y, x] = 0.0
            tri_id[y, x] = -1
            bary[y, x, 0] = 0.0
            bary[y, x, 1] = 0.0
            bary[y, x, 2] = 0.0
    rasterize_screen(xy, w, triangles, width, height, cull, winv, tri_id, bary, bands)
    depth = winv  # reused in place: inverse depth -> depth
    for y in numba.prange(height):
        for x in range(width):
            depth[y, x] = 1.0 / winv[y, x] if tri_id[y, x] >= 0 else np.inf
    return depth, tri_id, bary
