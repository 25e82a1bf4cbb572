"""Starting cameras without view hints: each photograph resected against the template.

The paper starts its iteration from rough hand-given camera directions (§2.1). When none are
given, each camera is estimated from its own marks alone: the marked points' template positions
and their pixels give a perspective-n-point problem (``cv2.solvePnP``: EPnP, Lepetit et al.
2009, then Levenberg–Marquardt on the reprojection error) for an assumed focal length. The
template is not the person, so these cameras are only a start; the joint solution refines them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError, InsufficientDataError
from facesynth.typing import F64

__all__ = ["MIN_RESECTION_POINTS", "resect_camera", "resect_cameras", "view_hint"]

MIN_RESECTION_POINTS = 6


def resect_camera(
    points_3d: F64, pixels: F64, focal_px: float, width: int, height: int, *, name: str = "image"
) -> Camera:
    """The camera (principal point at the image centre) that best maps ``points_3d`` (N, 3) to
    ``pixels`` (N, 2) with focal length ``focal_px``.

    Raises:
        InsufficientDataError: fewer than 6 points, or OpenCV finds no pose.
    """
    import cv2

    obj = as_array(points_3d, "points_3d", ("N", 3), contiguous=True)
    img = as_array(pixels, "pixels", (len(obj), 2), contiguous=True)
    if len(obj) < MIN_RESECTION_POINTS:
        raise InsufficientDataError(
            f"{name}: {len(obj)} marked point(s); a camera needs at least {MIN_RESECTION_POINTS} to be "
            "estimated without a view hint"
        )
    if not focal_px > 0:
        raise InputError(f"focal_px: expected a positive focal length, got {focal_px}")
    K = np.array([[focal_px, 0.0, (width - 1) / 2], [0.0, focal_px, (height - 1) / 2], [0.0, 0.0, 1.0]])
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_EPNP)
    if ok:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, rvec, tvec, True, flags=cv2.SOLVEPNP_ITERATIVE)
    R, _ = cv2.Rodrigues(rvec) if ok else (None, None)
    t = np.asarray(tvec, dtype=np.float64).ravel() if ok else None
    if not ok or R is None or t is None or not np.all(np.isfinite(R)) or not np.all(np.isfinite(t)):
        raise InsufficientDataError(f"{name}: no camera pose explains its marks (resection failed)")
    cam = Camera.centred(np.asarray(R, dtype=np.float64), t, focal_px, width, height)
    if np.median(cam.depth(obj)) <= 0:
        raise InsufficientDataError(f"{name}: the resected camera sees its marks from behind")
    return cam


def resect_cameras(
    annotations: Annotations, template_vertices: F64, focal_px: Mapping[str, float]
) -> dict[str, Camera]:
    """:func:`resect_camera` for every image of ``annotations`` from its ``pose`` points."""
    out = {}
    for name, info in annotations.images.items():
        pts = [(p.vertex, p.at[name]) for p in annotations.points_for("pose") if name in p.at]
        if not pts:
            continue
        ids = np.array([v for v, _ in pts], dtype=np.int64)
        xy = np.array([xy for _, xy in pts], dtype=np.float64)
        out[name] = resect_camera(
            template_vertices[ids], xy, float(focal_px[name]), info.width, info.height, name=f"image {name!r}"
        )
    return out


def view_hint(camera: Camera, target: F64) -> tuple[float, float]:
    """(azimuth_deg, elevation_deg) of ``camera`` seen from ``target`` (DESIGN.md's view hint)."""
    d = camera.centre - np.asarray(target, dtype=np.float64)
    d /= np.linalg.norm(d)
    return float(np.degrees(np.arctan2(d[0], d[2]))), float(np.degrees(np.arcsin(np.clip(d[1], -1.0, 1.0))))
