"""``facesynth locate``: the camera of a new photograph of a built expression (model fixed)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError, ProjectError
from facesynth.images import Photo, load_image
from facesynth.lens import load_calibration, undistort_image
from facesynth.pose.locate import LocateResult, locate_by_features, locate_camera
from facesynth.project.model import Project, check_name, load_project
from facesynth.template import IBUG_POSE, Template, load_template
from facesynth.texture.photos import load_photos
from facesynth.typing import F64

__all__ = ["Located", "consistent_marks", "locate_photo", "model_photos", "rematched_points"]

# A located camera is resected again from the consistent marks only when this many of its pose
# points were re-matched (a resection needs six; a few more keep it from being a guess).
MIN_CONSISTENT_POINTS = 10
# ... and only from a build photograph within this angle of the new one: patches correlate while
# the view changes little (the landmark stage chains its re-matching through neighbours for the
# same reason). Measured, held-out views re-matched from the nearest build photograph: the LPS
# scan's 16-view build, 5 deg away, the face 2.3 px -> 0.7 px off; UTwente subject1 from two
# views, the right photograph 19 deg from the middle one: held-out PSNR -0.4 to -1.3 dB on four
# of five expressions (+0.6 on the smile).
MAX_REMATCH_TURN_DEG = 15.0
# ... and seeing the face at nearly the same scale (pixels per centimetre, either way): the
# correlation window is the same size in both photographs.
MAX_REMATCH_SCALE = 1.25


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


def consistent_marks(
    annotations: Annotations,
    photos: Sequence[Photo],
    image: NDArray[np.floating],
    points68: F64,
    start: Camera,
    face_width_px: float,
    centre: F64,
) -> F64 | None:
    """(68, 2) ``points68`` (detected in ``image``) with the non-jaw points re-matched by
    correlation from the marks of the build's photograph whose camera turns least from ``start``
    (:func:`facesynth.landmarks.annotate.consistent_views`, as the landmark stage re-matches its
    own photographs to one reference); NaN where a match fails. Landmarks slide with the view by
    pixels, and the model's landmark vertices were fitted to the re-matched marks, not to fresh
    detections: on the LPS scan's 16-view build, a held-out view's landmarks put its face 2.3 px
    off on average (2.2 deg), re-matched 0.7 px (1.3 deg), after which its feature matches agree
    with them and place it 0.15 px off. ``annotations``: the build's; ``photos``: its
    photographs with their cameras (:func:`model_photos`); ``face_width_px``: for the
    correlation window (:func:`facesynth.landmarks.annotate.scaled_window`); ``centre`` (3,):
    the face's centre on the model, for the scale. None where no marked photograph is within
    :data:`MAX_REMATCH_TURN_DEG` of ``start``, or it sees the face at another scale
    (:data:`MAX_REMATCH_SCALE`).

    Raises:
        ProjectError: none of ``photos`` is one of the annotations' photographs.
    """
    from facesynth.landmarks import to_gray
    from facesynth.landmarks.annotate import consistent_views, scaled_window
    from facesynth.rotation import rotation_angle_deg

    marked = {p.name: p for p in photos if p.name in annotations.images}
    if not marked:
        raise ProjectError("photos: none of the build's marked photographs is among them")
    turn = {v: float(rotation_angle_deg(p.camera.R, start.R)) for v, p in marked.items()}
    near = min(turn, key=lambda v: turn[v])
    if turn[near] > MAX_REMATCH_TURN_DEG:
        return None
    cam = marked[near].camera
    scale = (start.f / float(start.depth(centre))) / (cam.f / float(cam.depth(centre)))
    if not (1.0 / MAX_REMATCH_SCALE <= scale <= MAX_REMATCH_SCALE):
        return None
    theirs = np.full((68, 2), np.nan)
    for point in annotations.points:
        label = point.label or ""
        if label.startswith("ibug") and label[4:].isdecimal() and int(label[4:]) < 68 and near in point.at:
            theirs[int(label[4:])] = point.at[near]
    held = "\0held"  # a name no photograph has
    half, search = scaled_window(face_width_px)
    views = consistent_views(
        {near: to_gray(marked[near].image), held: to_gray(np.asarray(image, dtype=np.float32))},
        {near: theirs, held: np.asarray(points68, dtype=np.float64)},
        near,
        half_size=half,
        search_px=search,
    )
    return np.asarray(views.points[held], dtype=np.float64)


def rematched_points(
    annotations: Annotations,
    photos: Sequence[Photo],
    image: NDArray[np.floating],
    points68: F64,
    start: Camera,
    face_width_px: float,
    centre: F64,
) -> F64:
    """(68, 2) the points a new photograph is located by: :func:`consistent_marks` where at
    least :data:`MIN_CONSISTENT_POINTS` of the pose points were re-matched, else ``points68``
    as detected (a copy)."""
    again = consistent_marks(annotations, photos, image, points68, start, face_width_px, centre)
    if (
        again is not None
        and np.all(np.isfinite(again[list(IBUG_POSE)]), axis=1).sum() >= MIN_CONSISTENT_POINTS
    ):
        return again
    return np.array(points68, dtype=np.float64)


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
    try:
        photos = model_photos(project, expression, camera_set)
    except (InputError, ProjectError):
        photos = []  # the build's photographs moved or gone: located by the detections alone
    if photos:
        points = rematched_points(
            folder.load_annotations(),
            photos,
            image,
            face.points,
            result.camera,
            face.width,
            marks[0].mean(axis=0),
        )
        ok = np.all(np.isfinite(points[ids]), axis=1)
        marks = (marks[0][ok], points[ids][ok])
        result = locate_camera(*marks, w, h, focal_px=known, name=path.name)
    # Features lifted onto the model are only as right as the model off the face: one whose
    # cameras the feature tracks fixed, not one from two photographs (see holdout_check).
    if not (features and camera_set.extra.get("tracks")):
        return Located(name=name, result=result, focal_source=source, camera=result.camera)
    photos = photos or model_photos(project, expression, camera_set)  # says what is missing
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
