"""``facesynth locate``: the camera of a new photograph of a built expression (model fixed)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import ProjectError
from facesynth.images import Photo, load_image
from facesynth.lens import load_calibration, undistort_image
from facesynth.pose.locate import LocateResult, locate_by_features, locate_camera
from facesynth.project.model import Project, check_name, load_project
from facesynth.template import IBUG_POSE, Template, load_template
from facesynth.texture.photos import load_photos

__all__ = ["Located", "locate_photo", "model_photos"]


@dataclass(frozen=True)
class Located:
    """The located camera under the photograph's stem, with how its focal length was chosen.

    Attributes:
        name: the photograph's stem.
        result: the landmarks' resection.
        focal_source: where the focal length came from.
        camera: the camera: feature-placed (``by == "features"``) or the landmarks'.
        by: ``"features"`` or ``"landmarks"``.
        feature_inliers: the feature matches the placement agreed with (0 when not placed).
    """

    name: str
    result: LocateResult
    focal_source: str
    camera: Camera
    by: str = "landmarks"
    feature_inliers: int = 0

    def camera_set(self) -> CameraSet:
        rms = self.result.rms_px if self.by == "landmarks" else None
        return CameraSet(cameras={self.name: self.camera}, rms_px=rms)


def model_photos(project: Project, expression: str, cameras: CameraSet) -> list[Photo]:
    """The photographs ``expression`` was built from, with ``cameras`` (its own) and masks: those
    with marks and those the build placed by feature matches."""
    folder = project.folder(expression)
    photos = load_photos(folder.load_annotations(), cameras, error=ProjectError)
    entry = project.expressions[expression]
    photos += folder.placed_photos({v: project.photo_path(p) for v, p in entry.photos.items()})
    return folder.with_masks(photos)


def locate_photo(
    root: str | os.PathLike[str],
    expression: str,
    photo: str | os.PathLike[str],
    *,
    focal: str | float = "auto",
    template: Template | None = None,
    features: bool = True,
) -> Located:
    """Place ``photo`` relative to the built model of ``expression``: by its landmarks, then
    (``features``, and the expression's cameras adjusted to feature tracks) by feature matches
    with the expression's photographs lifted onto the model
    (:func:`facesynth.pose.locate.locate_by_features`; the landmarks' camera where that fails).

    ``focal``: a number of pixels; ``"free"`` (estimated from this photograph alone: weakly
    determined); ``"auto"`` (default): the calibration's for a calibrated camera of that name,
    else the expression's own cameras' focal length when the photograph has their size (the same
    camera), else free.
    """
    from facesynth.landmarks import detect_landmarks

    project = load_project(root)
    project.require(expression)
    folder = project.folder(expression)
    if not folder.is_posed():
        raise ProjectError(f"expression {expression!r} is not built yet (run facesynth build first)")
    tmpl = load_template() if template is None else template
    vertices = folder.read_vertices()
    cams = folder.load_cameras().cameras
    path = Path(photo)
    name = check_name(path.stem, f"photograph {path}")
    image = load_image(path)
    h, w = image.shape[:2]
    known: float | None = None
    source = "estimated from this photograph"
    if project.calibration is not None:
        calib = load_calibration(project.root / project.calibration)
        if name in calib.cameras:
            image = undistort_image(image, calib.cameras[name])
            known, source = calib.cameras[name].f, "calibration"
    if isinstance(focal, (int, float)):
        known, source = float(focal), "given"
    elif focal == "auto" and known is None:
        same = [c.f for c in cams.values() if (c.width, c.height) == (w, h)]
        if same:
            known, source = float(np.median(same)), f"the {expression!r} cameras' (same image size)"
    elif focal not in ("auto", "free"):
        raise ProjectError(f"focal: expected a number of pixels, 'auto' or 'free', got {focal!r}")
    elif focal == "free":
        known, source = None, "estimated from this photograph"
    face = detect_landmarks(
        image,
        name=path.name,
        select=project.settings.face_select,
        model=project.settings.resolved_landmark_model,
    )
    ids = np.array(IBUG_POSE)
    marks = (vertices[tmpl.landmarks68[ids]], face.points[ids])
    result = locate_camera(*marks, w, h, focal_px=known, name=path.name)
    camera_set = folder.load_cameras()
    # Features lifted onto the model are only as right as the model off the face: one whose
    # cameras the feature tracks fixed, not one from two photographs (see holdout_check).
    if not (features and camera_set.extra.get("tracks")):
        return Located(name=name, result=result, focal_source=source, camera=result.camera)
    photos = model_photos(project, expression, camera_set)
    found = locate_by_features(
        image, vertices, tmpl.triangles, photos, result.camera, marks=marks, name=path.name
    )
    return Located(
        name=name,
        result=result,
        focal_source=source,
        camera=found.camera,
        by=found.by,
        feature_inliers=found.placement.inliers if found.by == "features" else 0,
    )
