"""Compiled blend evaluation: ``x_v = sum_e W[e, v] x_{e, v}``, parallel over vertices."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.render._sample_kernel import texel_cell

__all__ = ["blend", "shade_blend"]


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


@numba.njit(cache=True, parallel=True, error_model="numpy")
def shade_blend(
    tri_id: NDArray[np.int32],
    bary: NDArray[np.float32],
    triangles: NDArray[np.int64],
    corner_uvs: NDArray[np.float64],
    tri_material: NDArray[np.int64],
    weights: NDArray[np.float64],
    texels: NDArray[np.float32],
    offset: NDArray[np.int64],
    shape: NDArray[np.int64],
    factor: int,
    background: float,
) -> NDArray[np.float64]:
    """Per output pixel, the mean over its ``factor``² fragments of
    ``sum_e w_e(fragment) T_{e, material}(uv)`` (bilinear), clipped to [0, 1].

    ``weights`` (E, V) are interpolated with the fragment's barycentrics (Gouraud). Textures live
    in one flat buffer: texture (material m, expression e) starts at ``offset[m, e]`` (-1: none)
    with ``shape[m, e] = (height, width)``; corner UVs are already shifted into [0, 1].
    """
    Hs, Ws = tri_id.shape
    H, W = Hs // factor, Ws // factor
    E = weights.shape[0]
    out = np.empty((H, W, 3))
    inv = 1.0 / (factor * factor)
    for y in numba.prange(H):
        for x in range(W):
            acc0 = 0.0
            acc1 = 0.0
            acc2 = 0.0
            for sy in range(factor):
                for sx in range(factor):
                    py = y * factor + sy
                    px = x * factor + sx
                    t = tri_id[py, px]
                    if t < 0:
                        acc0 += background
                        acc1 += background
                        acc2 += background
                        continue
                    b0, b1, b2 = bary[py, px, 0], bary[py, px, 1], bary[py, px, 2]
                    u = b0 * corner_uvs[t, 0, 0] + b1 * corner_uvs[t, 1, 0] + b2 * corner_uvs[t, 2, 0]
                    v = b0 * corner_uvs[t, 0, 1] + b1 * corner_uvs[t, 1, 1] + b2 * corner_uvs[t, 2, 1]
                    m = tri_material[t]
                    i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
                    c0 = 0.0
                    c1 = 0.0
                    c2 = 0.0
                    for e in range(E):
                        w = b0 * weights[e, i0] + b1 * weights[e, i1] + b2 * weights[e, i2]
                        if w == 0.0 or offset[m, e] < 0:
                            continue
                        th, tw = shape[m, e, 0], shape[m, e, 1]
                        base = offset[m, e]
                        xa, ax = texel_cell(u * (tw - 1), tw)
                        ya, ay = texel_cell((1.0 - v) * (th - 1), th)
                        k00 = base + (ya * tw + xa) * 3
                        k01 = k00 + 3
                        k10 = k00 + tw * 3
                        k11 = k10 + 3
                        w00 = (1.0 - ax) * (1.0 - ay)
                        w01 = ax * (1.0 - ay)
                        w10 = (1.0 - ax) * ay
                        w11 = ax * ay
                        c0 += w * (
                            w00 * texels[k00] + w01 * texels[k01] + w10 * texels[k10] + w11 * texels[k11]
                        )
                        c1 += w * (
                            w00 * texels[k00 + 1]
                            + w01 * texels[k01 + 1]
                            + w10 * texels[k10 + 1]
                            + w11 * texels[k11 + 1]
                        )
                        c2 += w * (
                            w00 * texels[k00 + 2]
                            + w01 * texels[k01 + 2]
                            + w10 * texels[k10 + 2]
                            + w11 * texels[k11 + 2]
                        )
                    acc0 += c0
                    acc1 += c1
                    acc2 += c2
            out[y, x, 0] = min(max(acc0 * inv, 0.0), 1.0)
            out[y, x, 1] = min(max(acc1 * inv, 0.0), 1.0)
            out[y, x, 2] = min(max(acc2 * inv, 0.0), 1.0)
    return out
