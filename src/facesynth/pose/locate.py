"""A new photograph's camera, the model held fixed (``facesynth locate``).

Beyond the paper (whose cameras all come from the joint solution, §2.1): once an expression is
built, another photograph of it (a view left out of the build, a later snapshot) is placed by
resection against the fitted mesh: its landmarks' pixels against the mesh vertices they mark.
Rotation, translation and, unless known, the focal length are found by minimising the
reprojection error with a Huber loss (stray landmarks), started from EPnP at several focal
lengths (:func:`facesynth.pose.resection.resect_camera`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError, InsufficientDataError
from facesynth.pose.init import START_FOCAL_FACTORS
from facesynth.pose.photos import HUBER_PX
from facesynth.pose.resection import resect_camera
from facesynth.rotation import rodrigues
from facesynth.typing import F64

__all__ = ["LocateResult", "locate_camera"]


@dataclass(frozen=True)
class LocateResult:
    """The located camera, its RMS reprojection error over the marks it kept, and which marks
    it kept (residual under ``max(3 px, 3 x RMS)``)."""

    camera: Camera
    rms_px: float
    inliers: NDArray[np.bool_]


def _refine(cam: Camera, X: F64, x: F64, fix_focal: bool) -> Camera:
    w, h = cam.width, cam.height
    cx, cy = (w - 1) / 2, (h - 1) / 2
    R0 = cam.R

    def unpack(p: F64) -> tuple[F64, F64, float]:
        R = rodrigues(p[:3]) @ R0
        f = cam.f if fix_focal else float(np.exp(p[6]))
        return R, p[3:6], f

    def residuals(p: F64) -> F64:
        R, t, f = unpack(p)
        q = X @ R.T + t
        proj = f * q[:, :2] / q[:, 2:3] + (cx, cy)
        out: F64 = (proj - x).ravel()
        return out

    p0 = np.concatenate([np.zeros(3), cam.t, [] if fix_focal else [np.log(cam.f)]])
    sol = least_squares(residuals, p0, loss="huber", f_scale=HUBER_PX, x_scale="jac", max_nfev=200)
    R, t, f = unpack(sol.x)
    return Camera.centred(R, t, f, w, h)


def locate_camera(
    points_3d: F64,
    pixels: F64,
    width: int,
    height: int,
    *,
    focal_px: float | None = None,
    name: str = "photograph",
) -> LocateResult:
    """The camera that sees ``points_3d`` (N, 3) at ``pixels`` (N, 2) in a ``width x height``
    photograph (principal point at its centre); ``focal_px`` when known, else estimated.

    Raises:
        InsufficientDataError: fewer than 6 marks, or no camera explains them.
    """
    X = as_array(points_3d, "points_3d", ("N", 3))
    x = as_array(pixels, "pixels", (len(X), 2))
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(x))):
        raise InputError("points_3d, pixels: must be finite")
    focals = [focal_px] if focal_px is not None else [k * max(width, height) for k in START_FOCAL_FACTORS]
    best: tuple[float, Camera] | None = None
    for f in focals:
        try:
            start = resect_camera(X, x, float(f), width, height, name=name)
        except InsufficientDataError:
            continue
        cam = _refine(start, X, x, fix_focal=focal_px is not None)
        err = np.linalg.norm(cam.project(X) - x, axis=1)
        cost = float(np.sum(np.where(err < HUBER_PX, err**2, 2 * HUBER_PX * err - HUBER_PX**2)))
        if np.all(cam.depth(X) > 0) and (best is None or cost < best[0]):
            best = (cost, cam)
    if best is None:
        raise InsufficientDataError(f"{name}: no camera explains its landmarks (is the face in it?)")
    cam = best[1]
    err = np.linalg.norm(cam.project(X) - x, axis=1)
    rms = float(np.sqrt(np.mean(err**2)))
    inliers = err <= max(3.0, 3.0 * rms)
    if inliers.sum() >= 6 and not inliers.all():
        cam = _refine(cam, X[inliers], x[inliers], fix_focal=focal_px is not None)
        err = np.linalg.norm(cam.project(X) - x, axis=1)
    rms = float(np.sqrt(np.mean(err[inliers] ** 2)))
    return LocateResult(camera=cam, rms_px=rms, inliers=inliers)
