"""Image comparison for texture tests: PSNR, SSIM, sharpness and a UV-seam visibility metric."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from skimage.metrics import structural_similarity

from facesynth.errors import InputError
from facesynth.render import Fragments, TexturedMesh

__all__ = [
    "BAND_EDGES_PX",
    "BandDetail",
    "detail_by_band",
    "gradient_energy",
    "psnr",
    "seam_ratio",
    "ssim",
    "uv_islands",
]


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
    return float(_gradient_magnitude(np.asarray(image, dtype=np.float32).mean(axis=2))[region].mean())


def _gradient_magnitude(grey: NDArray[np.float32]) -> NDArray[np.float32]:
    """(H, W) Sobel gradient magnitude of a grey image."""
    import cv2

    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    return np.asarray(np.sqrt(gx * gx + gy * gy), dtype=np.float32)


# Band edges (Gaussian standard deviations, pixels) of :func:`detail_by_band`: finest first.
BAND_EDGES_PX = (1.0, 2.0, 4.0, 8.0)


@dataclass(frozen=True)
class BandDetail:
    """How much of a photograph's detail a render has, band by band (:func:`detail_by_band`).

    Attributes:
        edges_px: (B,) the Gaussian standard deviations between the bands; band 0 is finer than
            ``edges_px[0]``, band ``B`` coarser than ``edges_px[-1]``.
        energy: (B + 1,) the render's mean gradient magnitude in each band over the photograph's
            (the sharpness of :func:`gradient_energy`, band by band).
        correlation: (B + 1,) the normalised correlation of render and photograph in each band:
            1 where the render's detail is the photograph's, in place; detail that is there but
            misplaced by a pixel or two adds to ``energy`` and not to this.
    """

    edges_px: tuple[float, ...]
    energy: tuple[float, ...]
    correlation: tuple[float, ...]


def detail_by_band(
    image: ArrayLike,
    reference: ArrayLike,
    region: NDArray[np.bool_],
    edges_px: tuple[float, ...] = BAND_EDGES_PX,
) -> BandDetail:
    """Split the grey ``image`` and ``reference`` ((H, W, 3)) into difference-of-Gaussian bands
    (Burt and Adelson 1983) and compare them band by band over ``region``: energy ratio and
    correlation (:class:`BandDetail`). Mean gradient magnitude alone cannot tell a render whose
    eyes are a pixel off, all their detail there, from one that has them in place: the
    correlation can."""
    import cv2

    a = np.asarray(image, np.float32)
    b = np.asarray(reference, np.float32)
    m = np.asarray(region, bool)
    if a.shape != b.shape or a.ndim != 3 or a.shape[:2] != m.shape:
        raise InputError(
            "image, reference, region: expected (H, W, 3), (H, W, 3), (H, W); "
            f"got {a.shape}, {b.shape}, {m.shape}"
        )
    if not m.any():
        raise InputError("region: selects no pixel")
    if list(edges_px) != sorted(edges_px) or min(edges_px, default=0.0) <= 0:
        raise InputError(f"edges_px: expected increasing positive standard deviations, got {edges_px}")

    def bands(grey: NDArray[np.float32]) -> list[NDArray[np.float32]]:
        blurred = [grey, *(np.asarray(cv2.GaussianBlur(grey, (0, 0), s), np.float32) for s in edges_px)]
        return [blurred[i] - blurred[i + 1] for i in range(len(edges_px))] + [blurred[-1]]

    energy, correlation = [], []
    for x, y in zip(
        bands(a.mean(axis=2, dtype=np.float32)), bands(b.mean(axis=2, dtype=np.float32)), strict=True
    ):
        ex = _gradient_magnitude(x)[m].mean()
        ey = _gradient_magnitude(y)[m].mean()
        energy.append(float(ex / max(ey, 1e-12)))
        xv, yv = x[m].astype(np.float64), y[m].astype(np.float64)
        xv, yv = xv - xv.mean(), yv - yv.mean()
        norm = float(np.sqrt((xv * xv).sum() * (yv * yv).sum()))
        correlation.append(float((xv * yv).sum() / norm) if norm > 0 else 0.0)
    return BandDetail(tuple(float(e) for e in edges_px), tuple(energy), tuple(correlation))
