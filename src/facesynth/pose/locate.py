"""A new photograph's camera, the model held fixed (``facesynth locate``).

Beyond the paper (whose cameras all come from the joint solution, §2.1): once an expression is
built, another photograph of it (a view left out of the build, a later snapshot) is placed by
resection against the fitted mesh: its landmarks' pixels against the mesh vertices they mark.
Rotation, translation and, unless known, the focal length are found by minimising the
reprojection error with a Huber loss (stray landmarks), started from EPnP at several focal
lengths (:func:`facesynth.pose.resection.resect_camera`). :func:`locate_by_features` then
places it again by feature matches with the model's photographs, as a photograph without a face
is placed (:mod:`facesynth.pose.place`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError, InsufficientDataError
from facesynth.images import Photo
from facesynth.pose.init import START_FOCAL_FACTORS
from facesynth.pose.photos import HUBER_PX
from facesynth.pose.place import Placement, place_photo
from facesynth.pose.resection import resect_camera
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.typing import F64

__all__ = [
    "MAX_FEATURE_TURN_DEG",
    "MAX_LANDMARK_RMS_FACTOR",
    "FeatureLocation",
    "LocateResult",
    "locate_by_features",
    "locate_camera",
]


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


# A camera found by feature matches is kept only within this angle of the landmarks' one: more
# is a wrong placement (repeated texture, a mirrored match), not a refinement.
MAX_FEATURE_TURN_DEG = 10.0
# ... and only while the landmarks reproject within this factor of their own camera's RMS
# (measured: 1.15 where the features placed the camera right, 2.0 where they placed it on the
# hair and clothes; see locate_by_features).
MAX_LANDMARK_RMS_FACTOR = 1.5


@dataclass(frozen=True, eq=False)
class FeatureLocation:
    """A located camera refined by feature matches (:func:`locate_by_features`).

    Attributes:
        camera: the feature-placed camera, or the starting one where placement failed.
        by: ``"features"`` or ``"landmarks"`` (the start kept).
        placement: what the placement found (its inliers, or why it failed).
    """

    camera: Camera
    by: str
    placement: Placement


def locate_by_features(
    image: NDArray[np.floating],
    vertices: F64,
    triangles: NDArray[np.integer],
    photos: Sequence[Photo],
    start: Camera,
    *,
    marks: tuple[F64, F64] | None = None,
    name: str = "photograph",
) -> FeatureLocation:
    """The camera of ``image`` placed by SIFT matches with the model's own photographs lifted
    onto its mesh (:func:`facesynth.pose.place.place_photo`, with ``start``'s focal length),
    where the placement succeeds and agrees with ``start`` (the landmarks' camera) within
    :data:`MAX_FEATURE_TURN_DEG`; else ``start``. Landmarks slide with the view by pixels; the
    surface features the photographs share do not (on 16 renders of the LPS scan the landmarks'
    camera of a held-out view put the face a few pixels off, bigger and shifted: held-out PSNR
    24.0 dB, 26.6 dB placed by features, 26.6 dB with the true camera).

    ``marks``: ((N, 3) the model's landmark vertices, (N, 2) the landmarks found in ``image``):
    the feature camera is then kept only if it reprojects them within
    :data:`MAX_LANDMARK_RMS_FACTOR` of ``start``'s RMS. Features are found on hair, ears, neck and
    clothes too, where a model fitted from few views is least right: on UTwente subject1 built
    from two views, the right view's features placed its camera with the landmarks at 9.3 px
    RMS (4.6 px by the landmarks) and the held-out face at 25.3 dB (29.3 dB)."""
    found = place_photo(image, vertices, triangles, photos, focal_px=start.f, name=name)
    if found.camera is None:
        return FeatureLocation(start, "landmarks", found)
    turn = float(rotation_angle_deg(found.camera.R, start.R))
    if turn > MAX_FEATURE_TURN_DEG:
        why = f"placed {turn:.1f} deg from the landmarks' camera: not trusted"
        return FeatureLocation(start, "landmarks", replace(found, camera=None, failure=why))
    if marks is not None:
        X, x = marks
        rms = [
            float(np.sqrt(np.mean(np.sum((c.project(X) - x) ** 2, axis=1)))) for c in (start, found.camera)
        ]
        if rms[1] > MAX_LANDMARK_RMS_FACTOR * rms[0]:
            why = f"the landmarks reproject at {rms[1]:.1f} px with it ({rms[0]:.1f} px with theirs)"
            return FeatureLocation(start, "landmarks", replace(found, camera=None, failure=why))
    return FeatureLocation(found.camera, "features", found)
