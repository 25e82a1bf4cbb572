"""Photographs registered to each other on the surface before they are blended (beyond the paper).

Recovered cameras and shapes err by a few pixels between photographs. §3.2's weighted average
then blends the same feature from several places: the more photographs, the more ghosted the
eyes and mouth (on 16 renders of the LPS scan the texture re-rendered into a held-out view keeps
half the image's gradient energy, against two thirds from 3 of them). Following the colour-map
optimisation of Zhou and Koltun (SIGGRAPH 2014), restricted to each camera's pose:
:func:`register_photos` turns and shifts each photograph's camera slightly so that the colours
it gives points of the surface agree with the blend of the other photographs there, and repeats
with the blend of the moved cameras. The cameras are used for the texture only; the pose
stage's stay as they were.

Each camera's correction is a small rigid motion in its own frame (3 rotation, 3 translation
unknowns), found by :func:`scipy.optimize.least_squares` (a robust loss, Jacobian by finite
differences) on the colour differences at a few thousand visible surface points, first on
blurred photographs (a wider basin), then on sharper ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import TexturedMesh, _sample_kernel
from facesynth.rotation import rodrigues
from facesynth.texture.atlas import _contribution, prepare_views
from facesynth.texture.consistency import colour_corrections
from facesynth.typing import F32, F64

__all__ = ["Registration", "register_photos"]

# Surface points the colours are compared at (a random subset of the visible mesh vertices and
# triangle centres is plenty for 6 unknowns a photograph).
SAMPLES = 20000
# Gaussian blur (pixels of each photograph) of the coarse and the fine pass.
BLUR_PX = (3.0, 1.0)
# Colour differences beyond this (linear [0, 1] units) are down-weighted (soft L1): specular
# highlights and the background at the silhouette must not pull a camera.
LOSS_SCALE = 0.05
# A correction that moves the photograph's points by more than this (median, pixels) is not a
# registration but a different pose: it is refused and the camera kept.
MAX_SHIFT_PX = 12.0
# Fewer photographs than this are returned as they are. Two only have each other: measured on
# UTwente subject1 built from two views (the third held out), registering them cost 1.03 dB on
# tongue-side and 0.14 dB on smile, and sharpness; with 3 and 16 renders of the LPS scan it
# gained 0.4 and 0.3 dB and 14 % and 33 % sharpness (benchmarks/accuracy_many_views.py).
# Since the pose stage adjusts the cameras to feature tracks (0.06-0.2 deg off on those renders,
# held-out view scored with the true camera): 3 renders +0.8 dB (SSIM -0.007, sharpness
# 0.98 -> 0.91), 16 renders -0.2 dB and SSIM 0.888 -> 0.846. Those 3-view figures were
# inflated by a mask that kept the background beside the far cheek (masks.marked_face); with
# it mended, on / off: 3 renders 25.38 / 25.37 dB, SSIM 0.784 / 0.781, sharpness 0.890 /
# 0.880; 16 renders 26.31 / 26.33 dB, SSIM 0.892 / 0.892, sharpness 0.869 / 0.871. Kept on: a
# wash with cameras this good, a gain where they are not.
MIN_PHOTOS = 3
# A photograph sharing fewer visible points with the others than this is left where it is.
MIN_POINTS = 50


@dataclass(frozen=True, eq=False)
class Registration:
    """What :func:`register_photos` did.

    Attributes:
        photos: the photographs with their registered cameras (same order and names).
        shift_px: photo name -> median displacement of its surface points in its image, pixels.
        kept: names of the photographs whose correction was refused (kept as they were).
        rms_before, rms_after: RMS colour difference from the others' blend, over the samples.
    """

    photos: list[Photo]
    shift_px: dict[str, float]
    kept: tuple[str, ...]
    rms_before: float
    rms_after: float


def _sample_points(mesh: TexturedMesh, n: int) -> tuple[F64, F64]:
    """Up to ``n`` surface points (vertices and triangle centres) with unit normals."""
    tri = mesh.triangles
    centres = mesh.vertices[tri].mean(axis=1)
    normals = np.cross(
        mesh.vertices[tri[:, 1]] - mesh.vertices[tri[:, 0]],
        mesh.vertices[tri[:, 2]] - mesh.vertices[tri[:, 0]],
    )
    length = np.linalg.norm(normals, axis=1)
    ok = length > 0
    points = np.concatenate([mesh.vertices, centres[ok]])
    norms = np.concatenate([mesh.normals, normals[ok] / length[ok, None]])
    if len(points) > n:
        pick = np.random.default_rng(0).choice(len(points), n, replace=False)
        points, norms = points[pick], norms[pick]
    return np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(norms, dtype=np.float64)


def image_gradient(image: F32) -> tuple[F32, F32]:
    """(d/dx, d/dy) of an (H, W, C) image by central differences (zero on the border rows and
    columns), the colour's derivative in the pixel position for :class:`_Motion`'s Jacobian."""
    gx = np.zeros_like(image)
    gy = np.zeros_like(image)
    gx[:, 1:-1] = 0.5 * (image[:, 2:] - image[:, :-2])
    gy[1:-1] = 0.5 * (image[2:] - image[:-2])
    return gx, gy


def _blurred(image: F32, sigma: float) -> F32:
    import cv2

    out: F32 = np.asarray(cv2.GaussianBlur(image, (0, 0), sigma), dtype=np.float32)
    return out


def _sample(image: F32, xy: F64) -> F64:
    """Bilinear colours (N, 3) at pixel positions (N, 2), clamped at the border (the render's
    kernel: exact in the position, where OpenCV's remap rounds it to 1/32 pixel and would hide
    the small steps the finite-difference Jacobians take)."""
    out = _sample_kernel.bilinear(image, np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]))
    return out.astype(np.float64)


def _colours(images: Sequence[F32], motions: Sequence[_Motion], points: F64, seen: NDArray[np.bool_]) -> F64:
    """(K, N, 3) each photograph's colour at the points it sees, through its motion."""
    out = np.zeros((len(images), len(points), 3))
    for k, image in enumerate(images):
        out[k, seen[k]] = _sample(image, motions[k].pixels(points[seen[k]]))
    return out


def _others(W: F64, corrected: F64, k: int) -> tuple[NDArray[np.int64], F64, F64]:
    """The points photograph ``k`` and some other see, the others' blend of their corrected
    colours there (M, 3), and the others' total weight (M,)."""
    others = W.sum(axis=0) - W[k]
    idx = np.nonzero((W[k] > 0) & (others > 1e-6))[0]
    blend = np.einsum("kn,knc->nc", W[:, idx], corrected[:, idx]) - W[k, idx, None] * corrected[k, idx]
    return idx, blend / others[idx, None], others[idx]


def register_photos(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    blur_px: Sequence[float] = BLUR_PX,
    jacobian: Literal["analytic", "numeric"] = "analytic",
) -> Registration:
    """Each photograph's camera corrected to agree in colour with the others on ``mesh``.

    One pass per entry of ``blur_px`` (the photographs blurred by that many pixels; coarse to
    fine), each against the blend of the cameras the pass before left. (Taking the corrections'
    common part out, as a mean motion of the world, was tried: on renders of the LPS scan with
    their true cameras it cost 2.2 dB more than it saved; the common part also slides the
    photographs over the mesh toward where its shape agrees with them.) (Zhou and Koltun also
    warp each image by a smooth 2D lattice for what a camera's motion cannot explain; tried
    here, a 5 x 5 lattice left the held-out sharpness of the 16-view LPS build unchanged, 0.709
    against 0.711, for twice the time, and was left out.)

    ``jacobian``: each camera's least squares with the residuals' derivative in closed form
    (default) or by scipy's finite differences (the reference ``benchmarks/bench_texture.py``
    times it against).

    Preconditions: ``mesh`` is what the photographs show, in their cameras' frame; fewer than
    :data:`MIN_PHOTOS` photographs are returned as they are.

    Raises:
        InputError: ``blur_px`` is empty or not positive, or a photograph sees nothing of the mesh.
    """
    if not blur_px or not all(np.isfinite(b) and b > 0 for b in blur_px):
        raise InputError(f"blur_px: expected positive numbers of pixels, got {blur_px!r}")
    if jacobian not in ("analytic", "numeric"):
        raise InputError(f"jacobian: expected 'analytic' or 'numeric', got {jacobian!r}")
    current = list(photos)
    if len(current) < MIN_PHOTOS:
        return Registration(current, {p.name: 0.0 for p in current}, (), 0.0, 0.0)
    points, normals = _sample_points(mesh, SAMPLES)
    views = prepare_views(mesh, current)
    K = len(current)
    W = np.zeros((K, len(points)))
    C = np.zeros((K, len(points), 3))
    for k, (photo, zbuf, feather) in enumerate(views):
        W[k], C[k] = _contribution(photo, zbuf, feather, points, normals, store=True)
    names = [p.name for p in current]
    corr = colour_corrections(names, W, C)
    gains = np.array([corr[n][0] for n in names])
    offsets = np.array([corr[n][1] for n in names])
    # The visibility and weights stay those of the starting cameras: the motions are small.
    seen = W > 0
    motions = [_Motion(p) for p in current]
    blurred = {sigma: [_blurred(p.image, sigma) for p in current] for sigma in set(blur_px)}
    final = blurred[blur_px[-1]]

    def disagreement() -> float:
        return _rms(W, _colours(final, motions, points, seen) * gains[:, None, :] + offsets[:, None, :])

    rms_before = disagreement()
    for sigma in blur_px:
        images = blurred[sigma]
        corrected = _colours(images, motions, points, seen) * gains[:, None, :] + offsets[:, None, :]
        for k, image in enumerate(images):
            idx, target, others = _others(W, corrected, k)
            if len(idx) < MIN_POINTS:
                continue
            weight = np.sqrt(W[k, idx] * others / (W[k, idx] + others))[:, None]
            motions[k].fit(image, points[idx], target, weight, gains[k], offsets[k], jacobian)
    moved: list[Photo] = []
    shift: dict[str, float] = {}
    kept = []
    for k, p in enumerate(current):
        pts = points[seen[k]]
        d = np.linalg.norm(motions[k].pixels(pts) - p.camera.project(pts), axis=1)
        shift[p.name] = float(np.median(d)) if len(d) else 0.0
        if shift[p.name] > MAX_SHIFT_PX:
            kept.append(p.name)
            motions[k] = _Motion(p)
            moved.append(p)
        else:
            moved.append(motions[k].apply(p))
    return Registration(moved, shift, tuple(kept), rms_before, disagreement())


class _Motion:
    """One photograph's correction: a rigid motion of its camera, ``x``: a rotation vector and
    a translation in the camera's frame."""

    def __init__(self, photo: Photo) -> None:
        self.photo = photo
        self.x = np.zeros(6)

    def camera(self, x: F64 | None = None) -> Camera:
        x = self.x if x is None else x
        cam = self.photo.camera
        turn = rodrigues(x[:3])
        return cam.replace(R=turn @ cam.R, t=turn @ cam.t + x[3:])

    def pixels(self, points: F64, x: F64 | None = None) -> F64:
        return self.camera(x).project(points)

    def fit(
        self, image: F32, pts: F64, target: F64, weight: F64, g: F64, o: F64, jacobian: str = "analytic"
    ) -> None:
        def rows(x: F64) -> F64:
            out: F64 = ((_sample(image, self.pixels(pts, x)) * g + o - target) * weight).ravel()
            return out

        derivative: dict[str, Any]
        if jacobian == "numeric":
            derivative = {"diff_step": np.full(6, 1e-3)}
        else:
            gx, gy = image_gradient(image)
            derivative = {"jac": lambda x: self._jacobian(pts, x, gx, gy, g[None, :] * weight)}
        fit = least_squares(
            rows, self.x, x_scale=_pose_scale(self.photo, pts), loss="soft_l1", f_scale=LOSS_SCALE,
            max_nfev=60, **derivative,
        )  # fmt: skip
        self.x = fit.x

    def _jacobian(self, pts: F64, x: F64, gx: F32, gy: F32, scale: F64) -> F64:
        """(3N, 6) derivatives of the rows (colour residuals, point-major) in ``x``: the
        image gradient at each point's pixel times the pixel's derivative in the camera's turn
        (a small turn ``d`` applied on the left of the current one: exact at ``x = 0``, where
        every pass starts, and off by ``|x| / 2`` of itself, a thousandth, at the few-pixel
        motions found) and shift. Replaces 12 colour lookups of all points per Jacobian (finite
        differences) by 2."""
        cam = self.camera(x)
        xc = pts @ cam.R.T + cam.t
        rotated = xc - x[3:]
        X, Y, Z = xc[:, 0], xc[:, 1], xc[:, 2]
        inv = 1.0 / Z
        du = np.zeros((len(pts), 3))
        dv = np.zeros((len(pts), 3))
        du[:, 0] = cam.f * inv
        du[:, 2] = -cam.f * X * inv * inv
        dv[:, 1] = cam.f * inv
        dv[:, 2] = -cam.f * Y * inv * inv

        # d(xc)/d(turn) = -[rotated]x, d(xc)/d(shift) = I.
        def through(d: F64) -> F64:
            out: F64 = np.concatenate([np.cross(rotated, d), d], axis=1)
            return out

        du6, dv6 = through(du), through(dv)
        uv = np.stack([cam.f * X * inv + cam.cx, cam.f * Y * inv + cam.cy], axis=1)
        sx, sy = _sample(gx, uv), _sample(gy, uv)
        J = (sx * scale)[:, :, None] * du6[:, None, :] + (sy * scale)[:, :, None] * dv6[:, None, :]
        out: F64 = J.reshape(-1, 6)
        return out

    def apply(self, photo: Photo) -> Photo:
        return replace(photo, camera=self.camera())


def _pose_scale(photo: Photo, points: F64) -> F64:
    """Typical sizes of the 6 unknowns: the turn and shift that move the points by a pixel."""
    cam = photo.camera
    depth = float(np.median(cam.depth(points)))
    turn = 1.0 / cam.f
    return np.array([turn, turn, turn, depth / cam.f, depth / cam.f, depth / cam.f * 10.0])


def _rms(W: F64, corrected: F64) -> float:
    """RMS difference of each photograph's corrected colours from the others' blend."""
    errs, weights = [], []
    for k in range(len(W)):
        idx, target, _ = _others(W, corrected, k)
        errs.append(np.sum((corrected[k, idx] - target) ** 2, axis=1))
        weights.append(W[k, idx])
    e, w = np.concatenate(errs), np.concatenate(weights)
    return float(np.sqrt(np.sum(w * e) / max(np.sum(w), 1e-12) / 3.0))
