"""Triangulation of marked points with known cameras (§2.3): the point nearest the viewing rays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.typing import F64

__all__ = ["Triangulated", "closest_point_on_ray", "triangulate"]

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
    dirs = np.stack([cam.ray_directions(x[None])[0] for cam, x in zip(cameras, px, strict=True)])
    centres = np.stack([cam.centre for cam in cameras])
    cosines = np.clip(dirs @ dirs.T, -1.0, 1.0)
    angle = float(np.arccos(cosines.min()))
    if angle < MIN_RAY_ANGLE_RAD:
        raise DegenerateDataError(
            f"{name}: its {len(px)} viewing rays are parallel (they meet at {np.degrees(angle):.2g} deg); "
            "the depth is not determined: mark it in views from different directions"
        )
    proj = np.eye(3)[None] - dirs[:, :, None] * dirs[:, None, :]
    A = proj.sum(axis=0)
    b = np.einsum("kij,kj->i", proj, centres)
    p = np.linalg.solve(A, b)
    err = [np.linalg.norm(cam.project(p[None])[0] - x) for cam, x in zip(cameras, px, strict=True)]
    return Triangulated(
        point=p,
        views=len(px),
        rms_px=float(np.sqrt(np.mean(np.square(err)))),
        ray_angle_deg=float(np.degrees(angle)),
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
