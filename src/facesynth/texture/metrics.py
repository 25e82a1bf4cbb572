"""Image comparison for texture tests: PSNR, SSIM, sharpness and a UV-seam visibility metric."""

from __future__ import annotations

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from skimage.metrics import structural_similarity

from facesynth.errors import InputError
from facesynth.render import Fragments, TexturedMesh

__all__ = ["gradient_energy", "psnr", "seam_ratio", "ssim", "uv_islands"]


def psnr(image: ArrayLike, reference: ArrayLike, mask: ArrayLike) -> float:
    """Peak signal-to-noise ratio (dB, peak 1) over the masked pixels."""
    a, b, m = np.asarray(image, float), np.asarray(reference, float), np.asarray(mask, bool)
    if not m.any():
        raise InputError("mask: selects no pixel")
    mse = float(np.mean((a[m] - b[m]) ** 2))
    return float("inf") if mse == 0 else 10.0 * float(np.log10(1.0 / mse))


def ssim(image: ArrayLike, reference: ArrayLike, mask: ArrayLike) -> float:
    """Mean structural similarity (Wang et al. 2004, scikit-image) over the masked pixels."""
    _, full = structural_similarity(  # type: ignore[no-untyped-call]
        np.asarray(reference, np.float64),
        np.asarray(image, np.float64),
        channel_axis=2,
        data_range=1.0,
        full=True,
    )
    return float(full.mean(axis=2)[np.asarray(mask, bool)].mean())


def uv_islands(mesh: TexturedMesh) -> NDArray[np.int64]:
    """(T,) UV island of each triangle: triangles sharing an edge with the same two UVs connect."""
    T = len(mesh.triangles)
    edges: dict[tuple[int, int, int, int], int] = {}
    rows, cols = [], []
    for t in range(T):
        for j in range(3):
            a, b = int(mesh.triangles[t, j]), int(mesh.triangles[t, (j + 1) % 3])
            ua, ub = int(mesh.triangle_uvs[t, j]), int(mesh.triangle_uvs[t, (j + 1) % 3])
            key = (a, b, ua, ub) if a < b else (b, a, ub, ua)
            other = edges.setdefault(key, t)
            if other != t:
                rows.append(t)
                cols.append(other)
    graph = scipy.sparse.coo_matrix(
        (np.ones(len(rows)), (np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64))),
        shape=(T, T),
    )
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)


def seam_ratio(
    image: ArrayLike, reference: ArrayLike, fragments: Fragments, islands: ArrayLike, mask: ArrayLike
) -> float:
    """Error-gradient energy at UV seams over that elsewhere in the mask (1 = no visible seam).

    A pixel is on a seam when a 4-neighbour shows another UV island. The energy is the squared
    gradient of ``image - reference``, so the reference's own edges do not count.
    """
    diff = np.asarray(image, float) - np.asarray(reference, float)
    gy, gx = np.gradient(diff.mean(axis=2))
    energy = gx * gx + gy * gy
    isl = np.where(fragments.mask, np.asarray(islands)[np.maximum(fragments.triangle, 0)], -1)
    seam = np.zeros_like(fragments.mask)
    for axis in (0, 1):
        a = np.moveaxis(isl, axis, 0)
        differ = (a[1:] != a[:-1]) & (a[1:] >= 0) & (a[:-1] >= 0)
        s = np.moveaxis(seam, axis, 0)
        s[1:] |= differ
        s[:-1] |= differ
    m = np.asarray(mask, bool)
    on, off = seam & m, ~seam & m
    if not on.any() or not off.any():
        return 1.0
    return float(energy[on].mean() / energy[off].mean())


def gradient_energy(image: ArrayLike, region: NDArray[np.bool_]) -> float:
    """Mean gradient magnitude (Sobel, of the grey image) over ``region``."""
    import cv2

    grey = np.asarray(image, dtype=np.float32).mean(axis=2)
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    return float(np.sqrt(gx * gx + gy * gy)[region].mean())
