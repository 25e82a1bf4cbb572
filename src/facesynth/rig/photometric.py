"""A photometric term for the tracker (beyond the paper): after the landmark solve, the head's
pose and the rig's weights are refined so that points on the face's surface look, in each
frame, as they looked in the calibration frame (a 3D-model Lucas-Kanade: Baker and Matthews,
"Lucas-Kanade 20 years on", IJCV 2004; the model-based variant of Vetter and Blanz's analysis by
synthesis without a lighting model).

Surface samples are drawn over the face's triangles (area-weighted); in the calibration frame
each is projected and the frame's grey level, blurred at a few scales, is kept as its reference.
In a later frame the residual of a sample is its reference minus the blurred frame at its
projection; its Jacobian is the blurred frame's gradient times the projection's derivative times
``d X / d (pose, weights)``, so the same Gauss-Newton step as the landmarks' carries both. A
Cauchy weight damps samples whose look changed (teeth showing, a fold), and only samples facing
the camera in both frames count. Coarse to fine (the largest blur first) widens the basin: the
landmark solve lands within a few pixels.

Why: the landmark detector under-reports expressions (on renders of a rig MediaPipe's marks move
by 0.44-0.86 of the shapes' motion), which no solve over the marks alone undoes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import unit_range
from facesynth.rig.model import PersonalRig
from facesynth.typing import F64

__all__ = ["PhotometricOptions", "SurfaceSamples", "facing_cosines", "grey_pyramid", "sample_image"]


@dataclass(frozen=True)
class PhotometricOptions:
    """The photometric term's settings (measured on rendered sequences of synthetic people's
    rigs in a photographic skin; ``benchmarks/accuracy_track.py``).

    Attributes:
        weight: the term's weight against the marks' (pixels per grey level in [0, 1]): 300
            took the weights' error from 0.25-0.30 to 0.05-0.09; 30 only to 0.19-0.22.
        blurs_px: the Gaussian blurs, coarse to fine.
        steps: Gauss-Newton steps at each blur.
        samples: surface samples over the face.
        robust: the least scale ``c`` of the Cauchy weight ``1 / (1 + (r / c)^2)`` on a
            sample's grey-level residual ``r`` (grey levels in [0, 1]).
        robust_mads: ``c`` in the residuals' median absolute deviations (each view, each step;
            3.5 = 2.385 standard deviations, Cauchy's usual constant). Measured on three
            rendered people, the head's worst frame: a fixed c of 0.02 0.73-1.88 degrees, 0.005
            0.57-0.80 (but nersemble-074's near-profile jawOpen r 0.88 -> 0.75), this 0.47-0.78
            with the real take's figures kept (a pseudo-Huber weight at 0.02: 1.13-2.30).
        marks_weight: the marks' weight during the refinement (they hold the pose where the
            face's look changed).
        min_facing: the least cosine between a sample's normal and its ray to the camera.
    """

    weight: float = 300.0
    blurs_px: tuple[float, ...] = (4.0, 2.0, 1.0)
    steps: int = 4
    samples: int = 4000
    robust: float = 0.003
    robust_mads: float = 3.5
    marks_weight: float = 0.3
    min_facing: float = 0.3

    def __post_init__(self) -> None:
        def number(v: object) -> bool:
            return (
                isinstance(v, (int, float, np.integer, np.floating))
                and not isinstance(v, bool)
                and bool(np.isfinite(v))
            )

        for name in ("weight", "robust", "robust_mads", "marks_weight"):
            v = getattr(self, name)
            if not (number(v) and v > 0):
                raise InputError(f"{name}: expected a positive number, got {v!r}")
        if not self.blurs_px or not all(number(b) and b > 0 for b in self.blurs_px):
            raise InputError(f"blurs_px: expected positive blurs, got {self.blurs_px!r}")
        for name, lo, hi in (("steps", 1, 20), ("samples", 100, 100_000)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and lo <= v <= hi):
                raise InputError(f"{name}: expected {lo}..{hi}, got {v!r}")
        if not (number(self.min_facing) and -1.0 <= self.min_facing < 1.0):
            raise InputError(f"min_facing: expected a cosine in [-1, 1), got {self.min_facing!r}")


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Points on the rig's surface and how they move.

    Attributes:
        points: (N, 3) at the neutral (cm).
        deltas: (S, N, 3) each shape's motion of them.
        normals: (N, 3) unit normals at the neutral.
    """

    points: F64
    deltas: F64
    normals: F64

    @classmethod
    def draw(
        cls, rig: PersonalRig, triangles: ArrayLike, region: ArrayLike, n: int, seed: int = 0
    ) -> SurfaceSamples:
        """``n`` samples over the ``triangles`` (T, 3) whose corners all lie in ``region`` (vertex
        ids), area-weighted, at random barycentric coordinates (``seed``).

        Raises:
            InputError: no triangle in the region.
        """
        if not (isinstance(n, (int, np.integer)) and n > 0):
            raise InputError(f"n: expected a positive number of samples, got {n!r}")
        T = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        ids = np.asarray(region, dtype=np.int64).reshape(-1)
        if T.size == 0 or T.min() < 0 or T.max() >= rig.n_vertices:
            raise InputError(f"triangles: expected vertex ids of the rig (0..{rig.n_vertices - 1})")
        if ids.size and (ids.min() < 0 or ids.max() >= rig.n_vertices):
            raise InputError(f"region: expected vertex ids of the rig (0..{rig.n_vertices - 1})")
        inside = np.zeros(rig.n_vertices, dtype=bool)
        inside[ids] = True
        T = T[inside[T].all(axis=1)]
        if not len(T):
            raise InputError("region: no triangle has all its corners in it")
        V = rig.neutral
        cross = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
        area = np.linalg.norm(cross, axis=1)
        rng = np.random.default_rng(seed)
        pick = rng.choice(len(T), n, p=area / area.sum())
        b = rng.dirichlet([1.0, 1.0, 1.0], n)
        corners = T[pick]
        points = np.einsum("nk,nkd->nd", b, V[corners])
        deltas = np.einsum("nk,snkd->snd", b, rig.deltas[:, corners])
        normals = cross[pick] / np.maximum(area[pick], 1e-12)[:, None]
        return cls(points, deltas, normals)


def grey_pyramid(
    image: ArrayLike, blurs_px: tuple[float, ...], window: tuple[int, int, int, int] | None = None
) -> list[tuple[F64, F64, F64]]:
    """Per blur: the grey image (H, W) in [0, 1] (the mean of the channels) blurred, and its x
    and y gradients (central differences, one-sided at the edges: ``numpy.gradient``'s).

    ``window`` (x0, y0, x1, y1), pixels: only that part of the image (its arrays (y1 - y0,
    x1 - x0), pixel (x0, y0) at [0, 0]); its values are the whole image's except within
    4 blurs of a window's edge that is not the image's.

    The blur is OpenCV's Gaussian with SciPy's ``gaussian_filter`` support (4 sigma) and edges
    (reflected): the same values (1e-16) in a third of the time.
    """
    import cv2

    a = np.asarray(image)
    if window is not None:
        x0, y0, x1, y1 = (int(v) for v in window)
        if not (0 <= x0 < x1 <= a.shape[1] and 0 <= y0 < y1 <= a.shape[0]):
            raise InputError(
                f"window: expected (x0, y0, x1, y1) inside the {a.shape[1]}x{a.shape[0]} image, got {window}"
            )
        a = a[y0:y1, x0:x1]
    if a.ndim == 3 and a.shape[2] >= 3:
        grey = a[..., 0].astype(np.float64)
        grey += a[..., 1]
        grey += a[..., 2]
        grey *= (1.0 / float(np.iinfo(a.dtype).max) if a.dtype.kind in "ui" else 1.0) / 3.0
    elif a.ndim == 2:
        grey = unit_range(a)
    else:
        raise InputError(f"image: expected (H, W) or (H, W, 3), got {a.shape}")
    if min(grey.shape) < 2:
        raise InputError(f"image: expected at least 2x2 pixels, got {a.shape}")
    out: list[tuple[F64, F64, F64]] = []
    for s in blurs_px:
        k = 2 * int(4.0 * s + 0.5) + 1
        g = np.asarray(cv2.GaussianBlur(grey, (k, k), s, borderType=cv2.BORDER_REFLECT), dtype=np.float64)
        gx = np.asarray(
            cv2.Sobel(g, cv2.CV_64F, 1, 0, ksize=1, scale=0.5, borderType=cv2.BORDER_REPLICATE),
            dtype=np.float64,
        )
        gy = np.asarray(
            cv2.Sobel(g, cv2.CV_64F, 0, 1, ksize=1, scale=0.5, borderType=cv2.BORDER_REPLICATE),
            dtype=np.float64,
        )
        gx[:, 0], gx[:, -1] = g[:, 1] - g[:, 0], g[:, -1] - g[:, -2]
        gy[0], gy[-1] = g[1] - g[0], g[-1] - g[-2]
        out.append((g, gx, gy))
    return out


def sample_image(image: F64, px: F64) -> F64:
    """(N,) ``image`` at the pixels ``px`` (N, 2), bilinear, edges held."""
    from scipy.ndimage import map_coordinates

    sampled: F64 = map_coordinates(image, [px[:, 1], px[:, 0]], order=1, mode="nearest")
    return sampled


def facing_cosines(samples: SurfaceSamples, cam: Camera, R: F64, t: F64, X: F64) -> F64:
    """(N,) the cosine between each sample's normal and its ray to ``cam``, the samples at
    ``X`` (N, 3, rig frame) under head pose (R, t) (``X_world = R X + t``)."""
    Xw = X @ R.T + t
    to_cam = cam.centre - Xw
    cos: F64 = np.sum((samples.normals @ R.T) * to_cam, axis=1) / np.linalg.norm(to_cam, axis=1)
    return cos
