"""Pose recovery for detected landmarks: view hints from resection, several starts, outliers.

Used by the pose and landmark stages of ``facesynth build`` (:mod:`facesynth.project.stages`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations
from facesynth.errors import InsufficientDataError
from facesynth.template import Template

__all__ = ["drop_outliers", "hint_from_landmarks", "robust_pose"]

F64 = NDArray[np.float64]
# Marks reprojecting worse than max(OUTLIER_MIN_PX, OUTLIER_MEDIAN_FACTOR x the median
# residual) after the first pose recovery are dropped before the second (for Gaussian noise the
# median 2D residual is about 1.18 sigma, so the factor 3 cuts at about 3.5 sigma).
OUTLIER_MIN_PX = 3.0
OUTLIER_MEDIAN_FACTOR = 3.0
ASSUMED_FOCAL_FACTOR = 1.2  # focal ~ 1.2 x the longer image side when guessing a view hint
# Focal lengths (x the longer image side) pose recovery is started from when none is known:
# from a wide-angle phone lens (about 0.8) to a portrait telephoto (about 3).
START_FOCAL_FACTORS = (0.9, 1.5, 2.5)
# The bundle adjustment holds each point within about this distance (cm) of the template
# (:func:`facesynth.pose.bundle.bundle_adjust`'s ``shape_sigma``): narrowly spaced views and
# detected landmarks leave the depth of the face trading off against the angles between the
# views. Measured on the UTwente rig (benchmarks/accuracy_rig.py): worst relative-rotation error
# over five expressions 3.97 deg without it, 1.82 deg at 0.5 cm (focal lengths unknown); with
# known focal lengths the depth is better determined and 1.0 cm is best (1.67 deg).
SHAPE_SIGMA_CM = 0.5
SHAPE_SIGMA_KNOWN_FOCAL_CM = 1.0


def hint_from_landmarks(
    points68: F64, template: Template, width: int, height: int, focal_px: float | None = None
) -> tuple[float, float]:
    """(azimuth_deg, elevation_deg) of a photograph's camera from its 68 landmarks alone.

    A resection against the template (:func:`facesynth.pose.resection.resect_camera`) with
    the principal point at the image centre and ``focal_px`` (default 1.2 x the longer side);
    the paper's solver only needs the rough direction (§2.1 starts from such a guess).
    """
    from facesynth.landmarks.annotate import IBUG_REFINE
    from facesynth.pose.resection import resect_camera, view_hint

    ids = np.array([i for i in range(68) if i not in IBUG_REFINE])
    pts = np.asarray(points68, dtype=np.float64)
    ids = ids[np.all(np.isfinite(pts[ids]), axis=1)]  # points left out by matching are NaN
    obj = template.vertices[template.landmarks68[ids]].astype(np.float64)
    f = ASSUMED_FOCAL_FACTOR * max(width, height) if focal_px is None else focal_px
    try:
        camera = resect_camera(obj, pts[ids], f, width, height)
    except InsufficientDataError:
        return 0.0, 0.0
    return view_hint(camera, obj.mean(axis=0))


def robust_pose(
    ann: Annotations,
    template: Template,
    mode: str,
    known: Mapping[str, float] | None,
    first: Mapping[str, Any] | None = None,
    exif: Mapping[str, float] | None = None,
) -> tuple[Any, str]:
    """Pose recovery (§2.1 + bundle adjustment) from several starts; the best that succeeds.

    Detected landmarks in narrowly spaced views leave the focal lengths and the depth of the
    face weakly determined, and the paper's iteration, started far off, can settle in a wrong
    basin (a face 10 cm from the lens). So it is started from the view hints and from each
    photograph's resection against the template at a few focal lengths (or the known ones), and
    the solution reprojecting best is kept (a Huber loss of 2 px keeps stray marks from
    deciding). The points are held near the template's shape (:data:`SHAPE_SIGMA_CM`); EXIF
    focal lengths, where the photographs have them, are a prior (10 %) and one more start.
    """
    from facesynth.errors import InputError as _InputError
    from facesynth.pose import recover_pose
    from facesynth.pose.resection import resect_cameras

    kwargs: dict[str, Any] = {
        "focal_mode": mode,
        "known_focal_px": known,
        "loss": "huber",
        "loss_scale_px": 2.0,
        "max_rms_px": 20.0,
    }
    kwargs["shape_sigma"] = SHAPE_SIGMA_KNOWN_FOCAL_CM if known else SHAPE_SIGMA_CM
    if exif:
        kwargs["focal_prior_px"] = dict(exif)
    side = {v: max(i.width, i.height) for v, i in ann.images.items()}
    starts: list[tuple[str, Mapping[str, Any] | None]] = []
    if first is not None:
        starts.append(("previous solution", first))
    starts.append(("view hints", None))
    candidates: list[tuple[str, dict[str, float]]] = []
    if known:
        candidates.append(("resection", dict(known)))
    else:
        if exif and set(exif) == set(side):
            candidates.append(("resection, EXIF focal lengths", dict(exif)))
        candidates += [
            (f"resection, f = {k:g} x image size", {v: k * s for v, s in side.items()})
            for k in START_FOCAL_FACTORS
        ]
    for label, focal in candidates:
        try:
            starts.append((label, resect_cameras(ann, template.vertices, focal)))
        except _InputError:
            continue
    best, best_label, failures = None, "", []
    weak = None  # a solution whose focal length only the template's shape determines
    for label, cams in starts:
        result = recover_pose(ann, template, start_cameras=cams, **kwargs)
        if not result.ok:
            assert result.failure is not None
            failures.append(f"from {label}: {result.failure.reason} ({result.failure.message})")
            usable = result.failure.reason == "ill_conditioned" and bool(result.cameras)
            if usable and (weak is None or result.rms_px < weak[0].rms_px):
                weak = (result, label)
            continue
        if best is None or result.rms_px < best.rms_px - 1e-9:
            best, best_label = result, label
    if best is None and weak is not None:
        # Two views whose axes meet cannot fix a focal length (Hartley & Zisserman 2003, §19.4);
        # the shape prior still gives one, from the template's depth. Kept, and said.
        best = replace(weak[0], failure=None)
        best_label = f"{weak[1]}; the focal length is set by the template's shape, not the photographs"
    if best is None:
        raise InsufficientDataError("pose recovery failed from every start: " + "; ".join(failures))
    return best, best_label


def drop_outliers(
    ann: Annotations, cameras: Mapping[str, Any], points: Mapping[int, F64], rms: float
) -> tuple[Annotations, int]:
    from dataclasses import replace

    residuals = [
        float(np.linalg.norm(cameras[v].project(points[p.vertex][None])[0] - xy))
        for p in ann.points
        if p.use == "pose" and p.vertex in points
        for v, xy in p.at.items()
    ]
    # A robust scale: a few stray marks must not raise the bar that is to catch them.
    limit = max(OUTLIER_MIN_PX, OUTLIER_MEDIAN_FACTOR * float(np.median(residuals))) if residuals else np.inf
    del rms
    kept, dropped = [], 0
    for p in ann.points:
        if p.use != "pose" or p.vertex not in points:
            kept.append(p)
            continue
        at = {}
        for view, xy in p.at.items():
            err = float(np.linalg.norm(cameras[view].project(points[p.vertex][None])[0] - xy))
            if err <= limit:
                at[view] = xy
            else:
                dropped += 1
        if len(at) >= 2:
            kept.append(replace(p, at=at))
        else:
            dropped += len(at)
    return replace(ann, points=tuple(kept)), dropped
