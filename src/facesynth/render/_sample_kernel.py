"""Compiled bilinear sampling of (H, W, C) float32 images at (N,) pixel coordinates."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba

__all__ = ["bilinear", "interpolate", "shade_textured", "texel_cell"]


@numba.njit(cache=True, inline="always")
def texel_cell(f: float, n: int) -> tuple[int, float]:
    """The bilinear cell of coordinate ``f`` along an axis of ``n`` samples (centres at
    integers): ``f`` clamped to [0, n - 1], then (lower index ``i``, weight ``a`` of ``i + 1``).

    The lower index is at most ``n - 2`` so ``i + 1`` is a valid sample; for ``n == 1`` it is
    -1 with ``a == 1``, so the wrapped sample -1 gets weight 0."""
    fc = min(max(f, 0.0), n - 1.0)
    i = min(int(fc), n - 2)
    return i, fc - i


@numba.njit(cache=True, parallel=True, error_model="numpy")
def bilinear(
    image: NDArray[np.float32], x: NDArray[np.float64], y: NDArray[np.float64]
) -> NDArray[np.float32]:
    """Sample at pixel coordinates (pixel centres at integers), clamping to the border."""
    H, W, C = image.shape
    n = x.shape[0]
    out = np.empty((n, C), dtype=np.float32)
    for k in numba.prange(n):
        x0, ax = texel_cell(x[k], W)
        y0, ay = texel_cell(y[k], H)
        x1 = min(x0 + 1, W - 1)
        y1 = min(y0 + 1, H - 1)
        for c in range(C):
            top = image[y0, x0, c] * (1.0 - ax) + image[y0, x1, c] * ax
            bottom = image[y1, x0, c] * (1.0 - ax) + image[y1, x1, c] * ax
            out[k, c] = top * (1.0 - ay) + bottom * ay
    return out


@numba.njit(cache=True, parallel=True, error_model="numpy")
def shade_textured(
    tri_id: NDArray[np.int32],
    bary: NDArray[np.float32],
    corner_uvs: NDArray[np.float64],
    texture: NDArray[np.float32],
    factor: int,
    background: float,
    tri_mask: NDArray[np.uint8],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per output pixel: mean over its ``factor``² fragments of the bilinear texture colour at
    the interpolated UV (background where empty); returns (colour (H, W, 3), coverage (H, W)).
    With a non-empty ``tri_mask`` (T,), fragments of unmasked triangles count as empty."""
    Hs, Ws = tri_id.shape
    H, W = Hs // factor, Ws // factor
    th, tw = texture.shape[0], texture.shape[1]
    colour = np.empty((H, W, 3))
    coverage = np.empty((H, W))
    inv = 1.0 / (factor * factor)
    for y in numba.prange(H):
        for x in range(W):
            r = 0.0
            g = 0.0
            b = 0.0
            hit = 0
            for sy in range(factor):
                for sx in range(factor):
                    py = y * factor + sy
                    px = x * factor + sx
                    t = tri_id[py, px]
                    if t >= 0 and tri_mask.shape[0] > 0 and tri_mask[t] == 0:
                        t = -1
                    if t < 0:
                        r += background
                        g += background
                        b += background
                        continue
                    hit += 1
                    b0, b1, b2 = bary[py, px, 0], bary[py, px, 1], bary[py, px, 2]
                    u = b0 * corner_uvs[t, 0, 0] + b1 * corner_uvs[t, 1, 0] + b2 * corner_uvs[t, 2, 0]
                    v = b0 * corner_uvs[t, 0, 1] + b1 * corner_uvs[t, 1, 1] + b2 * corner_uvs[t, 2, 1]
                    x0, ax = texel_cell(u * (tw - 1), tw)
                    y0, ay = texel_cell((1.0 - v) * (th - 1), th)
                    for c in range(3):
                        top = texture[y0, x0, c] * (1.0 - ax) + texture[y0, x0 + 1, c] * ax
                        bot = texture[y0 + 1, x0, c] * (1.0 - ax) + texture[y0 + 1, x0 + 1, c] * ax
                        val = top * (1.0 - ay) + bot * ay
                        if c == 0:
                            r += val
                        elif c == 1:
                            g += val
                        else:
                            b += val
            colour[y, x, 0] = r * inv
            colour[y, x, 1] = g * inv
            colour[y, x, 2] = b * inv
            coverage[y, x] = hit * inv
    return colour, coverage


@numba.njit(cache=True, parallel=True, error_model="numpy")
def interpolate(
    tri_id: NDArray[np.int32], bary: NDArray[np.float32], corners: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(H, W, C) barycentric interpolation of per-corner (T, 3, C) values; zeros where empty."""
    H, W = tri_id.shape
    C = corners.shape[2]
    out = np.zeros((H, W, C))
    for y in numba.prange(H):
        for x in range(W):
            t = tri_id[y, x]
            if t >= 0:
                for c in range(C):
                    out[y, x, c] = (
                        bary[y, x, 0] * corners[t, 0, c]
                        + bary[y, x, 1] * corners[t, 1, c]
                        + bary[y, x, 2] * corners[t, 2, c]
                    )
    return out
