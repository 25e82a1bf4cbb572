"""Self-calibration: the cameras' focal lengths and lens distortion from the project's own
photographs (beyond the paper, which assumes distortion-free cameras, §2.1).

A checkerboard (``facesynth calibrate``) gives a rig's intrinsics exactly; without one, the
landmarks and the feature tracks still leave one thing wrong: a lens's barrel distortion, taken
for perspective, lengthens the recovered focal length (the UTwente rig: k1 about -0.17, focal
lengths 20 % long from the tracks, 2.7 % from the same photographs undistorted).
:func:`self_calibrate` estimates every camera's focal length and radial distortion ``k1`` from
the feature tracks of every expression at once (:func:`facesynth.pose.refine_with_tracks` with
``k1=True``; one lens per camera name, and one rig when ``settings.camera_model`` is
``"fixed-rig"``), starting from the pose stage's cameras, and returns them as a
``facesynth/calibration@1`` document; :func:`facesynth.project.setup.set_calibration` makes the
project use it (the photographs are then undistorted and the focal lengths known).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from facesynth.errors import InsufficientDataError, ProjectError
from facesynth.images import load_image
from facesynth.lens import Calibration, Intrinsics
from facesynth.pose import TrackBundleOptions, TrackedExpression, refine_with_tracks
from facesynth.project.model import load_project
from facesynth.project.tracks import head_tracks
from facesynth.template import load_template

__all__ = ["SelfCalibration", "self_calibrate"]


@dataclass(frozen=True, eq=False)
class SelfCalibration:
    """What :func:`self_calibrate` found.

    Attributes:
        calibration: per camera name, its focal length and ``k1`` (principal point at the image
            centre, no other distortion).
        tracks: expression -> feature tracks used.
        track_rms_px: expression -> the tracks' RMS reprojection error with the calibration.
        focal_std: camera name -> the focal length's relative standard deviation (first order).
        start_focal_px: camera name -> the pose stage's focal length it started from (median over
            the expressions).
    """

    calibration: Calibration
    tracks: dict[str, int]
    track_rms_px: dict[str, float]
    focal_std: dict[str, float]
    start_focal_px: dict[str, float]


def self_calibrate(
    root: str | os.PathLike[str], *, expressions: Sequence[str] | None = None
) -> SelfCalibration:
    """Estimate the project's cameras' focal lengths and radial distortion (module docstring).

    Preconditions: the pose stage of every expression used has run (``facesynth build``); the
    project has no calibration yet; the photographs of one camera share its name in every
    expression.

    Raises:
        ProjectError: an unknown expression, one not built through its pose stage, a project
            already calibrated.
        InsufficientDataError: the tracks do not determine the focal lengths (too few
            photographs or tracks, or views whose axes meet through a long lens).
    """
    project = load_project(root)
    if project.calibration is not None:
        raise ProjectError(
            f"{project.root}: the project is calibrated already ({project.calibration}); nothing to estimate"
        )
    names = list(project.expressions) if expressions is None else list(expressions)
    template = load_template()
    tracked: dict[str, TrackedExpression] = {}
    for name in names:
        if name not in project.expressions:
            raise ProjectError(f"expressions: no expression {name!r} in the project")
        folder = project.folder(name)
        if not (folder.cameras.is_file() and folder.annotations.is_file()):
            raise ProjectError(f"{name}: its pose stage has not run; run facesynth build first")
        cams = folder.load_cameras()
        entry = project.expressions[name]
        images = {v: load_image(project.photo_path(entry.photos[v])) for v in cams.cameras}
        tracked[name] = TrackedExpression(
            cams, folder.load_annotations(), head_tracks(template, cams.cameras, images)
        )
    if not tracked:
        raise ProjectError("expressions: none to calibrate from")
    rig = project.settings.camera_model == "fixed-rig"
    result = refine_with_tracks(tracked, TrackBundleOptions(focal="per-camera", rig=rig, k1=True))
    if not result.track_rms_px:
        raise InsufficientDataError(
            "the photographs do not determine their cameras' intrinsics: " + "; ".join(result.notes)
        )
    focal: dict[str, list[float]] = {}
    start: dict[str, list[float]] = {}
    k1: dict[str, float] = {}
    size: dict[str, tuple[int, int]] = {}
    for name, per_view in result.focal_px.items():
        for view, (before, after) in per_view.items():
            focal.setdefault(view, []).append(after)
            start.setdefault(view, []).append(before)
            k1[view] = result.k1[name][view]
            cam = result.cameras[name].cameras[view]
            size[view] = (cam.width, cam.height)
    cameras = {}
    for view, fs in focal.items():
        w, h = size[view]
        distortion = np.array([k1[view], 0.0, 0.0, 0.0, 0.0])
        cameras[view] = Intrinsics(w, h, float(np.median(fs)), (w - 1) / 2, (h - 1) / 2, distortion)
    rms = {n: after for n, (_, after) in result.track_rms_px.items()}
    return SelfCalibration(
        calibration=Calibration(cameras, rms_px=float(np.sqrt(np.mean(np.square(list(rms.values())))))),
        tracks=dict(result.tracks),
        track_rms_px=rms,
        focal_std=dict(result.focal_std),
        start_focal_px={v: float(np.median(fs)) for v, fs in start.items()},
    )
