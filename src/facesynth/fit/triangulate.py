"""Triangulation of marked points with known cameras (§2.3): the point nearest the viewing rays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.typing import F64

__all__ = ["Triangulated", "TriangulatedMany", "closest_point_on_ray", "triangulate", "triangulate_many"]

# Rays closer than this to parallel (radians between the most separated pair) cannot fix depth.
MIN_RAY_ANGLE_RAD = np.radians(0.5)


@dataclass(frozen=True)
class Triangulated:
    """A triangulated point.

    Attributes:
        point: (3,) float64 world position.
        views: number of rays used.
        rms_px: RMS reprojection error over those views.
        ray_angle_deg: the largest angle between two of its rays (depth accuracy grows with it).
    """

    point: F64
    views: int
    rms_px: float
    ray_angle_deg: float


def closest_point_on_ray(camera: Camera, pixel: ArrayLike, near: ArrayLike) -> F64:
    """The point of ``pixel``'s viewing ray closest to ``near`` (a single view's answer, §2.3)."""
    d = camera.ray_directions(np.asarray(pixel, dtype=np.float64)[None])[0]
    c = camera.centre
    s = max(float((np.asarray(near, dtype=np.float64) - c) @ d), 0.0)
    out: F64 = c + s * d
    return out


def triangulate(
    cameras: Sequence[Camera], pixels: ArrayLike, *, name: str = "point", near: ArrayLike | None = None
) -> Triangulated:
    """The point minimising the summed squared distances to the viewing rays (linear LS).

    For rays ``c_k + s d_k`` (unit ``d_k``): ``sum_k (I - d_k d_k^T) x = sum_k (I - d_k d_k^T) c_k``.

    Args:
        cameras: the K cameras that see the point.
        pixels: (K, 2) its pixel positions.
        name: how errors refer to the point.
        near: with a single view, the returned point is the ray's point closest to this one.

    Raises:
        InputError: no views, shapes, a single view without ``near``.
        DegenerateDataError: the rays are (nearly) parallel, so the depth is not determined.
    """
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(cameras) != len(px) or len(px) == 0:
        raise InputError(f"{name}: need one pixel per camera and at least one view")
    if len(px) == 1:
        if near is None:
            raise InputError(f"{name}: seen in one view only; give `near` to pick a point on its ray")
        p = closest_point_on_ray(cameras[0], px[0], near)
        return Triangulated(point=p, views=1, rms_px=0.0, ray_angle_deg=0.0)
    many = triangulate_many(cameras, px[None])
    angle = float(many.ray_angle_deg[0])
    if not many.ok[0]:
        raise DegenerateDataError(
            f"{name}: its {len(px)} viewing rays are parallel (they meet at {angle:.2g} deg); "
            "the depth is not determined: mark it in views from different directions"
        )
    return Triangulated(point=many.point[0], views=len(px), rms_px=float(many.rms_px[0]), ray_angle_deg=angle)


@dataclass(frozen=True, eq=False)
class TriangulatedMany:
    """Points triangulated at once (:func:`triangulate_many`).

    Attributes:
        point: (N, 3) float64 world positions; NaN where ``ok`` is False.
        views: (N,) rays used per point.
        rms_px: (N,) RMS reprojection error over those views (NaN where not ``ok``).
        ray_angle_deg: (N,) the largest angle between two of its rays.
        ok: (N,) seen in at least two views whose rays are not (nearly) parallel.
    """

    point: F64
    views: NDArray[np.int64]
    rms_px: F64
    ray_angle_deg: F64
    ok: NDArray[np.bool_]


def triangulate_many(cameras: Sequence[Camera], pixels: ArrayLike) -> TriangulatedMany:
    """The least-squares point of each of N points' viewing rays, vectorised over the points
    (:func:`triangulate` is its one-point case; the stereo refinement triangulates thousands,
    one at a time that was a third of the fit's time).

    Args:
        cameras: the K cameras.
        pixels: (N, K, 2) each point's pixel in each view, NaN where a view does not see it.

    For rays ``c_k + s d_k`` (unit ``d_k``) of the views that see a point:
    ``sum_k (I - d_k d_k^T) x = sum_k (I - d_k d_k^T) c_k``. A point seen in fewer than two
    views, or whose rays are parallel (:data:`MIN_RAY_ANGLE_RAD`), is not ``ok`` (where
    :func:`triangulate` refuses it).

    Raises:
        InputError: shapes.
    """
    px = np.asarray(pixels, dtype=np.float64)
    K = len(cameras)
    if px.ndim != 3 or px.shape[1:] != (K, 2):
        raise InputError(f"pixels: expected shape (N, {K}, 2), got {px.shape}")
    N = len(px)
    seen = np.all(np.isfinite(px), axis=2)  # (N, K)
    filled = np.where(seen[..., None], px, 0.0)
    dirs = np.stack([cam.ray_directions(filled[:, k]) for k, cam in enumerate(cameras)], axis=1)
    dirs = np.where(seen[..., None], dirs, 0.0)
    centres = np.stack([cam.centre for cam in cameras])  # (K, 3)
    # The most separated pair of rays: the least cosine over pairs both views see.
    cos = np.einsum("nki,nli->nkl", dirs, dirs)
    both = seen[:, :, None] & seen[:, None, :]
    cos = np.where(both, np.clip(cos, -1.0, 1.0), np.inf)
    least = cos.min(axis=(1, 2))
    views = seen.sum(axis=1)
    angle = np.where(views >= 2, np.arccos(np.clip(least, -1.0, 1.0)), 0.0)
    ok = (views >= 2) & (angle >= MIN_RAY_ANGLE_RAD)
    proj = seen[..., None, None] * (np.eye(3) - dirs[..., :, None] * dirs[..., None, :])  # (N, K, 3, 3)
    A = proj.sum(axis=1)
    b = np.einsum("nkij,kj->ni", proj, centres)
    point = np.full((N, 3), np.nan)
    if ok.any():
        point[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
    err = np.full((N, K), np.nan)
    for k, cam in enumerate(cameras):
        err[:, k] = np.linalg.norm(cam.project(point) - px[:, k], axis=1)
    sq = np.where(seen & ok[:, None], err**2, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.where(ok, np.sqrt(sq.sum(axis=1) / np.maximum(views, 1)), np.nan)
    return TriangulatedMany(
        point=point, views=views.astype(np.int64), rms_px=rms, ray_angle_deg=np.degrees(angle), ok=ok
    )


def triangulate_marks(
    cameras: Mapping[str, Camera], at: Mapping[str, ArrayLike], *, name: str, near: ArrayLike | None = None
) -> Triangulated:
    """:func:`triangulate` for a mark given as image name -> pixel, checking the cameras exist."""
    missing = [k for k in at if k not in cameras]
    if missing:
        raise InputError(f"{name}: no camera for image(s) {missing} (cameras: {sorted(cameras)})")
    names = list(at)
    return triangulate([cameras[k] for k in names], np.array([at[k] for k in names]), name=name, near=near)
