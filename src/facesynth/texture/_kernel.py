"""Compiled per-texel work of texture extraction: surface points, weights, blended colours."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.render._sample_kernel import texel_cell
from facesynth.typing import F32, F64

__all__ = [
    "accumulate_photo",
    "gather_texels",
    "push_pull",
    "scatter_colour",
    "scatter_texels",
    "surface_points",
]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def surface_points(
    tri: NDArray[np.int32], bary: F32, vertices: F64, triangles: NDArray[np.int64], normals: F64
) -> tuple[F64, F64]:
    """(N, 3) points and unit normals at N fragments (triangle id, barycentrics)."""
    n = tri.shape[0]
    p = np.empty((n, 3))
    nn = np.empty((n, 3))
    for k in numba.prange(n):
        t = tri[k]
        for c in range(3):
            p[k, c] = 0.0
            nn[k, c] = 0.0
        for j in range(3):
            v = triangles[t, j]
            b = bary[k, j]
            for c in range(3):
                p[k, c] += b * vertices[v, c]
                nn[k, c] += b * normals[v, c]
        length = np.sqrt(nn[k, 0] ** 2 + nn[k, 1] ** 2 + nn[k, 2] ** 2)
        if length > 0:
            for c in range(3):
                nn[k, c] /= length
    return p, nn


@numba.njit(cache=True, error_model="numpy", inline="always")
def _catmull_rom(t: float) -> tuple[float, float, float, float]:
    """Weights of the samples at -1, 0, 1, 2 for a point at ``t`` in [0, 1] (Keys 1981's
    interpolating cubic, a = -1/2: it passes through the samples and reproduces quadratics)."""
    t2 = t * t
    t3 = t2 * t
    return (
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    )


@numba.njit(cache=True, parallel=True, error_model="numpy")
def accumulate_photo(
    points: F64,
    normals: F64,
    R: F64,
    t: F64,
    f: float,
    cx: float,
    cy: float,
    zbuf: F64,
    feather: F64,
    image: F32,
    tolerance: float,
    view_weight: float,
    allowed: NDArray[np.int64],
    bit: int,
    gain: F64,
    offset: F64,
    acc_w: F64,
    acc_c: F64,
    out_w: F32,
    out_c: F32,
    store: bool,
) -> None:
    """One photograph's contribution ``m_k = F_k P_k V_k`` to every point (§3.1-3.3).

    ``view_weight`` is ``V_k`` (1 for view-independent textures). ``allowed`` (N,) bitmasks say
    which photographs may texture each point (§3.4: eyes from the frontal one, ears from the
    side ones); this photograph is bit ``bit``. An empty ``allowed`` allows all.

    Adds ``m_k`` to ``acc_w`` and ``m_k (gain I_k + offset)`` to ``acc_c``; with ``store`` also
    writes ``m_k`` and the uncorrected colour to ``out_w`` / ``out_c``. Visibility: the point's
    depth is at most ``(1 + tolerance)`` times the z-buffer's at its (nearest) pixel.

    The colour is interpolated with the Catmull-Rom cubic (:func:`_catmull_rom`), not
    bilinearly: the texture resamples the photograph once and every render resamples the texture
    again, and two bilinear resamplings soften the detail a texel holds. Measured (held-out
    views, sharpness = gradient energy over the photograph's; PSNR / SSIM): UTwente neutral from
    two views, bilinear 0.829 (29.49 dB / 0.868), Catmull-Rom 0.865 (29.47 / 0.864), Mitchell-
    Netravali 0.840 (29.50 / 0.867); LPS from 16 renders 0.868 -> 0.893 (SSIM 0.893 both).
    """
    H, W = zbuf.shape
    cam_x = -(R[0, 0] * t[0] + R[1, 0] * t[1] + R[2, 0] * t[2])
    cam_y = -(R[0, 1] * t[0] + R[1, 1] * t[1] + R[2, 1] * t[2])
    cam_z = -(R[0, 2] * t[0] + R[1, 2] * t[1] + R[2, 2] * t[2])
    for k in numba.prange(points.shape[0]):
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        xc = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz + t[0]
        yc = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz + t[1]
        zc = R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz + t[2]
        if store:
            out_w[k] = 0.0
        if allowed.shape[0] > 0 and ((allowed[k] >> bit) & 1) == 0:
            continue
        if zc <= 0.0:
            continue
        u = f * xc / zc + cx
        v = f * yc / zc + cy
        iu = int(np.floor(u + 0.5))
        iv = int(np.floor(v + 0.5))
        if iu < 0 or iu >= W or iv < 0 or iv >= H:
            continue
        if zc > zbuf[iv, iu] * (1.0 + tolerance):
            continue
        dx, dy, dz = cam_x - px, cam_y - py, cam_z - pz
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        cos = (normals[k, 0] * dx + normals[k, 1] * dy + normals[k, 2] * dz) / dist
        if cos <= 0.0:
            continue
        w = feather[iv, iu] * cos * view_weight
        if w <= 0.0:
            continue
        acc_w[k] += w
        if store:
            out_w[k] = w
        # The colour at (u, v), interpolated by the Catmull-Rom cubic over 4 x 4 pixels.
        x0, ax = texel_cell(u, W)
        y0, ay = texel_cell(v, H)
        wx = _catmull_rom(ax)
        wy = _catmull_rom(ay)
        # The 4 x 4 taps, border pixels repeated.
        xs = (max(x0 - 1, 0), x0, min(x0 + 1, W - 1), min(x0 + 2, W - 1))
        ys = (max(y0 - 1, 0), y0, min(y0 + 1, H - 1), min(y0 + 2, H - 1))
        for c in range(3):
            col = 0.0
            for j in range(4):
                row = 0.0
                for i in range(4):
                    row += wx[i] * image[ys[j], xs[i], c]
                col += wy[j] * row
            acc_c[k, c] += w * (gain[c] * col + offset[c])
            if store:
                out_c[k, c] = col


@numba.njit(cache=True, parallel=True, error_model="numpy")
def scatter_colour(flat: NDArray[np.int64], acc_w: F64, acc_c: F64, n_pixels: int, background: float) -> F64:
    """(n_pixels, 3) image: ``acc_c / acc_w`` at the pixels ``flat``, background elsewhere."""
    out = np.empty((n_pixels, 3))
    for k in numba.prange(n_pixels):
        out[k, 0] = background
        out[k, 1] = background
        out[k, 2] = background
    for j in numba.prange(flat.shape[0]):
        w = acc_w[j]
        if w > 1e-9:
            for c in range(3):
                out[flat[j], c] = acc_c[j, c] / w
    return out


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _push(colour: F64, weight: F64) -> tuple[F64, F64]:
    H, W = weight.shape
    h, w = (H + 1) // 2, (W + 1) // 2
    C = colour.shape[2]
    out_c = np.zeros((h, w, C))
    out_w = np.zeros((h, w))
    for y in numba.prange(h):
        for x in range(w):
            total = 0.0
            for dy in range(2):
                for dx in range(2):
                    yy, xx = 2 * y + dy, 2 * x + dx
                    if yy < H and xx < W and weight[yy, xx] > 0:
                        wt = weight[yy, xx]
                        total += wt
                        for c in range(C):
                            out_c[y, x, c] += wt * colour[yy, xx, c]
            if total > 0:
                for c in range(C):
                    out_c[y, x, c] /= total
            out_w[y, x] = min(total, 1.0)
    return out_c, out_w


@numba.njit(cache=True, error_model="numpy")
def _upsampled(coarse: F64, y: int, x: int, c: int) -> float:
    """The coarser level's colour at fine pixel (y, x), bilinear between the coarse pixels'
    centres (nearest-pixel lookups made the fill blocky: flat squares of 2^k texels)."""
    h, w = coarse.shape[0], coarse.shape[1]
    fy = min(max((y + 0.5) * 0.5 - 0.5, 0.0), h - 1.0)
    fx = min(max((x + 0.5) * 0.5 - 0.5, 0.0), w - 1.0)
    y0, x0 = int(fy), int(fx)
    y1, x1 = min(y0 + 1, h - 1), min(x0 + 1, w - 1)
    ay, ax = fy - y0, fx - x0
    top = coarse[y0, x0, c] * (1.0 - ax) + coarse[y0, x1, c] * ax
    bottom = coarse[y1, x0, c] * (1.0 - ax) + coarse[y1, x1, c] * ax
    return float(top * (1.0 - ay) + bottom * ay)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _pull(fine_colour: F64, fine_weight: F64, coarse: F64) -> F64:
    H, W = fine_weight.shape
    C = fine_colour.shape[2]
    out = np.empty((H, W, C))
    for y in numba.prange(H):
        for x in range(W):
            wt = fine_weight[y, x]
            for c in range(C):
                out[y, x, c] = wt * fine_colour[y, x, c] + (1.0 - wt) * _upsampled(coarse, y, x, c)
    return out


def push_pull(image: NDArray[np.floating], known: NDArray[np.bool_]) -> NDArray[np.floating]:
    """Push-pull fill (Gortler et al. 1996), in place: unknown pixels from the known ones, coarse
    to fine; returns ``image``."""
    # Unknown pixels carry weight 0, so their (garbage) colour never counts, and the last pull
    # keeps every known pixel exactly: no masked copies of the full-size image are needed.
    levels = []
    colour = np.ascontiguousarray(image)
    weight = known.astype(np.float64)
    while min(weight.shape) > 1:
        levels.append((colour, weight))
        colour, weight = _push(colour, weight)
    for fine_colour, fine_weight in reversed(levels[1:]):
        colour = _pull(fine_colour, fine_weight, colour)
    # The finest level is written straight into the image (known pixels stay as they are).
    _pull_into(image, known, colour)
    return image


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _pull_into(image: NDArray[np.floating], known: NDArray[np.bool_], coarse: F64) -> None:
    H, W = known.shape
    for y in numba.prange(H):
        for x in range(W):
            if not known[y, x]:
                for c in range(image.shape[2]):
                    image[y, x, c] = _upsampled(coarse, y, x, c)


@numba.njit(cache=True)
def gather_texels(
    tri_id: NDArray[np.int32], bary: F32, subset: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int32], F32, NDArray[np.bool_]]:
    """Covered texels of a UV raster in one pass: (flat indices, global triangle, barycentrics,
    (S, S) covered mask)."""
    H, W = tri_id.shape
    n = 0
    for y in range(H):
        for x in range(W):
            if tri_id[y, x] >= 0:
                n += 1
    flat = np.empty(n, dtype=np.int64)
    tri = np.empty(n, dtype=np.int32)
    b = np.empty((n, 3), dtype=np.float32)
    inside = np.zeros((H, W), dtype=np.bool_)
    k = 0
    for y in range(H):
        for x in range(W):
            t = tri_id[y, x]
            if t >= 0:
                flat[k] = y * W + x
                tri[k] = subset[t]
                b[k, 0], b[k, 1], b[k, 2] = bary[y, x, 0], bary[y, x, 1], bary[y, x, 2]
                inside[y, x] = True
                k += 1
    return flat, tri, b, inside


@numba.njit(cache=True, parallel=True, error_model="numpy")
def scatter_texels(
    flat: NDArray[np.int64], acc_w: F64, acc_c: F64, min_weight: float, size: int
) -> tuple[F32, NDArray[np.bool_], F64]:
    """(S, S, 3) blended colour, (S, S) seen mask and (S, S) total weight from per-texel sums."""
    n_pix = size * size
    tex = np.zeros((n_pix, 3), dtype=np.float32)
    seen = np.zeros(n_pix, dtype=np.bool_)
    weight = np.zeros(n_pix)
    for j in numba.prange(flat.shape[0]):
        i = flat[j]
        w = acc_w[j]
        weight[i] = w
        if w > min_weight:
            seen[i] = True
            for c in range(3):
                tex[i, c] = acc_c[j, c] / w
    return tex.reshape(size, size, 3), seen.reshape(size, size), weight.reshape(size, size)
