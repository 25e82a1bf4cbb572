"""Automatic facial landmarks: dlib's HOG face detector and its 68-point shape predictor, or
MediaPipe's face mesh (:mod:`facesynth.landmarks.mediapipe`), both as the template's 68 points.

The paper marks feature points by hand and names automatic modelling as future work (§7). Here
the 68 points of the iBUG / Multi-PIE markup come from dlib's ensemble-of-regression-trees
predictor (Kazemi & Sullivan, "One millisecond face alignment with an ensemble of regression
trees", CVPR 2014), whose model file ships in the PyPI package ``face_recognition_models``; nothing
is downloaded at run time. The 68 points map one-to-one onto the template's ``landmarks68``.

Coordinates follow DESIGN.md: ``(0, 0)`` is the centre of the top-left pixel (dlib reports
integer pixel indices in that same convention).

:func:`detect_views` detects the one face of each photograph of a scene and gives a view where
none was found a second look, knowing the size of the face in the others.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import DetectionError, InputError, NoFaceError
from facesynth.typing import F64

__all__ = [
    "DETECTION_MAX_SIDE",
    "FACE_SELECTS",
    "LANDMARK_CHOICES",
    "LANDMARK_MODELS",
    "RETRY_THRESHOLD",
    "RETRY_WIDTH_RANGE",
    "FaceDetection",
    "FaceSelect",
    "LandmarkChoice",
    "LandmarkModel",
    "ViewDetections",
    "check_face_select",
    "check_landmark_model",
    "detect_faces",
    "detect_landmarks",
    "detect_views",
    "landmark_model_path",
    "landmarks_in_box",
    "resolve_landmark_model",
]

# Which face of a photograph with several (see :func:`detect_landmarks`).
FaceSelect = Literal["dominant", "largest", "only"]
FACE_SELECTS: tuple[FaceSelect, ...] = get_args(FaceSelect)
# Which model finds the landmarks: dlib's (trained on iBUG 300-W, non-commercial images) or
# MediaPipe's face mesh (Apache-2.0), where it is installed.
LandmarkModel = Literal["dlib", "mediapipe"]
LANDMARK_MODELS: tuple[LandmarkModel, ...] = get_args(LandmarkModel)
# A setting may also say "auto": MediaPipe's where it is installed (its licence lets the results
# be used for anything), dlib's otherwise.
LandmarkChoice = Literal["auto", "dlib", "mediapipe"]
LANDMARK_CHOICES: tuple[LandmarkChoice, ...] = get_args(LandmarkChoice)
# MediaPipe's face-detection confidence at dlib's default threshold (0) and below it (a second
# look at a view whose face was missed).
MEDIAPIPE_CONFIDENCE = 0.5
MEDIAPIPE_RETRY_CONFIDENCE = 0.2

# Faces are searched for on a copy whose longer side is at most this (pixels); the shape
# predictor then runs on the full-resolution photograph. dlib's detector finds faces down to
# about 80 px at its default scale, and with one upsampling step about 40 px, so a face must
# cover about 1/30 of the longer side of the picture.
DETECTION_MAX_SIDE = 1280
# With ``select="dominant"`` a second face at least this fraction of the largest one's width
# makes the photograph ambiguous.
AMBIGUOUS_WIDTH_RATIO = 0.6
# Detector score threshold of the second look at a view where no face was found while the other
# views of the scene have one (dlib's default is 0).
RETRY_THRESHOLD = -0.8
# The second look accepts a face this many times the median width found in the other views.
RETRY_WIDTH_RANGE = (0.7, 1.4)


@dataclass(frozen=True)
class FaceDetection:
    """One detected face.

    Attributes:
        box: (4,) float64 ``x0, y0, x1, y1`` of the detector's square, pixels.
        score: the detector's confidence (larger is surer; 0 is its default threshold).
        points: (68, 2) float64 landmark positions, iBUG-68 order, pixels.
    """

    box: F64
    score: float
    points: F64

    @property
    def width(self) -> float:
        return float(self.box[2] - self.box[0])

    @property
    def interocular(self) -> float:
        """Distance between the outer eye corners (iBUG 36 and 45), pixels."""
        return float(np.linalg.norm(self.points[36] - self.points[45]))


def landmark_model_path() -> Path:
    """The 68-point shape predictor's file, from the installed ``face_recognition_models``."""
    override = os.environ.get("FACESYNTH_LANDMARK_MODEL")
    if override:
        path = Path(override)
        if not path.is_file():
            raise InputError(f"FACESYNTH_LANDMARK_MODEL: no such file {path}")
        return path
    try:
        import face_recognition_models
    except ImportError:  # pragma: no cover - a dependency of the package
        raise InputError(
            "automatic landmarks need the package face_recognition_models (pip install "
            "face_recognition_models==0.3.0), or FACESYNTH_LANDMARK_MODEL naming "
            "shape_predictor_68_face_landmarks.dat"
        ) from None
    return Path(face_recognition_models.pose_predictor_model_location())


@lru_cache(maxsize=2)
def _models(model_path: str) -> tuple[Any, Any]:
    import dlib

    return dlib.get_frontal_face_detector(), dlib.shape_predictor(model_path)


def _as_uint8(image: NDArray[Any], name: str) -> NDArray[np.uint8]:
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 8 or a.shape[1] < 8:
        raise InputError(f"{name}: expected an (H, W, 3) RGB image, got shape {a.shape}")
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    f = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(f)):
        raise InputError(f"{name}: the image holds NaN or infinite values")
    return np.ascontiguousarray(np.clip(np.round(f * 255.0), 0, 255).astype(np.uint8))


def detect_faces(
    image: NDArray[Any],
    *,
    name: str = "image",
    upsample: int = 1,
    threshold: float = 0.0,
    max_side: int = DETECTION_MAX_SIDE,
    model: LandmarkModel = "dlib",
) -> list[FaceDetection]:
    """Every face the ``model`` finds in ``image``, largest first, each with its 68 landmarks.

    Args:
        image: (H, W, 3) RGB, float in [0, 1] (:func:`facesynth.images.load_image`) or uint8.
        name: how messages call the image.
        upsample: the detector's upsampling steps on the reduced copy (finds smaller faces, costs
            about 4x per step).
        threshold: the detector's score threshold; below 0 it finds harder faces (tilted, small,
            in a crowd) at the price of false ones.
        max_side: faces are searched on a copy reduced to at most this longer side.
        model: ``"dlib"`` (its HOG detector and 68-point predictor) or ``"mediapipe"`` (its face
            mesh; ``upsample`` and ``max_side`` do not apply, ``threshold`` below 0 lowers its
            detection confidence). A MediaPipe face's box is the square around its 68 points
            and its score the detection confidence it was found at.
    """
    check_landmark_model(model, "model")
    rgb = _as_uint8(image, name)
    if model == "mediapipe":
        return _mediapipe_faces(rgb, threshold)
    detector, predictor = _models(str(landmark_model_path()))
    import dlib

    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    small = rgb
    if scale < 1.0:
        import cv2

        size = (round(w * scale), round(h * scale))
        small = np.asarray(cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    rects, scores, _ = detector.run(small, upsample, float(threshold))
    out = []
    for rect, score in zip(rects, scores, strict=True):
        corners = [rect.left(), rect.top(), rect.right() + 1, rect.bottom() + 1]
        box = np.array(corners, dtype=np.float64) / scale
        full = dlib.rectangle(*(round(v) for v in (box[0], box[1], box[2] - 1, box[3] - 1)))
        shape = predictor(rgb, full)
        pts = np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float64)
        out.append(FaceDetection(box=box, score=float(score), points=pts))
    out.sort(key=lambda d: -d.width)
    return out


def check_landmark_model(model: object, what: str, error: type[InputError] = InputError) -> None:
    """Raise ``error``, naming ``what``, unless ``model`` is one of :data:`LANDMARK_MODELS`."""
    if model not in LANDMARK_MODELS:
        raise error(f"{what}: expected one of {', '.join(map(repr, LANDMARK_MODELS))}, got {model!r}")


def resolve_landmark_model(choice: LandmarkChoice) -> LandmarkModel:
    """The model a setting means: ``"auto"`` is ``"mediapipe"`` where MediaPipe's face mesh can be
    imported, else ``"dlib"``."""
    if choice not in LANDMARK_CHOICES:
        raise InputError(
            f"landmark model: expected one of {', '.join(map(repr, LANDMARK_CHOICES))}, got {choice!r}"
        )
    if choice != "auto":
        return choice
    from facesynth.landmarks.mediapipe import mediapipe_available

    return "mediapipe" if mediapipe_available() else "dlib"


def _mediapipe_faces(rgb: NDArray[np.uint8], threshold: float) -> list[FaceDetection]:
    from facesynth.landmarks.mediapipe import mediapipe_points, mediapipe_to_ibug68

    confidence = MEDIAPIPE_CONFIDENCE if threshold >= 0 else MEDIAPIPE_RETRY_CONFIDENCE
    out = []
    for points in mediapipe_points(rgb, min_confidence=confidence):
        pts = mediapipe_to_ibug68(points)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, half = (lo + hi) / 2, float(np.max(hi - lo)) / 2
        box = np.array([centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half])
        out.append(FaceDetection(box=box, score=confidence, points=pts))
    out.sort(key=lambda d: -d.width)
    return out


def landmarks_in_box(image: NDArray[Any], box: F64, *, name: str = "image") -> FaceDetection:
    """The 68 landmarks of the face inside ``box`` (``x0, y0, x1, y1``), skipping detection
    (for a face the detector misses, given by hand or by a previous photograph)."""
    rgb = _as_uint8(image, name)
    b = np.asarray(box, dtype=np.float64).ravel()
    if b.shape != (4,) or not np.all(np.isfinite(b)) or not (b[2] > b[0] and b[3] > b[1]):
        raise InputError(f"box: expected x0, y0, x1, y1 with x1 > x0 and y1 > y0, got {b.tolist()}")
    _, predictor = _models(str(landmark_model_path()))
    import dlib

    shape = predictor(rgb, dlib.rectangle(*(round(v) for v in (b[0], b[1], b[2] - 1, b[3] - 1))))
    pts = np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float64)
    return FaceDetection(box=b, score=float("nan"), points=pts)


def check_face_select(select: object, what: str, error: type[InputError] = InputError) -> None:
    """Raise ``error``, naming ``what``, unless ``select`` is one of :data:`FACE_SELECTS`."""
    if select not in FACE_SELECTS:
        choices = ", ".join(repr(c) for c in FACE_SELECTS[:-1]) + f" or {FACE_SELECTS[-1]!r}"
        raise error(f"{what}: expected {choices}, got {select!r}")


def detect_landmarks(
    image: NDArray[Any],
    *,
    name: str = "image",
    select: FaceSelect = "dominant",
    upsample: int = 1,
    model: LandmarkModel = "dlib",
) -> FaceDetection:
    """The one face of a photograph, with its 68 landmarks.

    Args:
        image: as for :func:`detect_faces`.
        name: how messages call the image (e.g. its file name).
        select: which face when there are several: ``"only"`` refuses any photograph with more
            than one; ``"dominant"`` (default) takes the largest unless another is nearly as
            large (:data:`AMBIGUOUS_WIDTH_RATIO`), the usual case of a bystander in the
            background; ``"largest"`` always takes the largest.
        model: as for :func:`detect_faces`.

    Raises:
        NoFaceError: no face.
        DetectionError: several faces the selection rule cannot choose between.
    """
    check_face_select(select, "select")
    faces = detect_faces(image, name=name, upsample=upsample, model=model)
    if not faces:
        needs = (
            "dlib's detector needs a roughly frontal face, up to about 45 degrees turned, at least "
            "1/30 of the picture wide"
            if model == "dlib"
            else "MediaPipe's needs a face up to about 60 degrees turned, at least 1/10 of the picture"
        )
        raise NoFaceError(f"{name}: no face found ({needs}); mark its points by hand instead")
    if len(faces) > 1:
        boxes = ", ".join(f"{f.width:.0f} px wide at ({f.box[0]:.0f}, {f.box[1]:.0f})" for f in faces)
        ambiguous = select == "only" or (
            select == "dominant" and faces[1].width >= AMBIGUOUS_WIDTH_RATIO * faces[0].width
        )
        if ambiguous:
            raise DetectionError(
                f"{name}: {len(faces)} faces found ({boxes}); crop the photograph to one person, "
                "or choose the largest face with select='largest'"
            )
    return faces[0]


@dataclass(frozen=True, eq=False)
class ViewDetections:
    """The one face of each photograph of a scene.

    Attributes:
        faces: view -> its face, in the order of the photographs.
        second_look: the views whose face was found only by the second look.
        left_out: view -> why it has no face (with ``skip_faceless``: a profile, a back view).
    """

    faces: Mapping[str, FaceDetection]
    second_look: frozenset[str]
    left_out: Mapping[str, str] = field(default_factory=dict)


def detect_views(
    images: Mapping[str, NDArray[Any]],
    *,
    names: Mapping[str, str] | None = None,
    select: FaceSelect = "dominant",
    retry_threshold: float = RETRY_THRESHOLD,
    width_range: tuple[float, float] = RETRY_WIDTH_RANGE,
    skip_faceless: bool = False,
    model: LandmarkModel = "dlib",
) -> ViewDetections:
    """The face of each of several photographs of one person (:func:`detect_landmarks`).

    The same face at the same distance is in the other views: where none is found, the view
    is looked at again with the detector's threshold lowered to ``retry_threshold`` (turned or
    closed-eyed faces score low), accepting only a face whose width lies within ``width_range``
    times the median width of the faces found in the other views (those of earlier second looks
    included); the best-scoring such face is taken.

    Args:
        images: view -> (H, W, 3) RGB photograph, as for :func:`detect_faces`.
        names: view -> how messages call its photograph (e.g. its file name); the view's name
            where not given.
        select: as for :func:`detect_landmarks`.
        skip_faceless: a view without a face even at the second look is left out (listed in
            :attr:`ViewDetections.left_out` with the reason) instead of raising.
        model: as for :func:`detect_faces`.

    Raises:
        NoFaceError: a view without a face even at the second look (unless ``skip_faceless``),
            or no face in any view.
        DetectionError: as for :func:`detect_landmarks`.
    """
    lo, hi = width_range
    faces: dict[str, FaceDetection] = {}
    missed: dict[str, NoFaceError] = {}
    for view, image in images.items():
        name = view if names is None else names.get(view, view)
        try:
            faces[view] = detect_landmarks(image, name=name, select=select, model=model)
        except NoFaceError as error:
            missed[view] = error
    left_out: dict[str, str] = {}
    for view, exc in missed.items():
        if not faces:
            raise exc
        width = float(np.median([f.width for f in faces.values()]))
        name = view if names is None else names.get(view, view)
        near = [
            f
            for f in detect_faces(images[view], name=name, threshold=retry_threshold, model=model)
            if lo * width <= f.width <= hi * width
        ]
        if not near:
            if not skip_faceless:
                raise exc
            left_out[view] = str(exc)
            continue
        faces[view] = max(near, key=lambda f: f.score)
    return ViewDetections(
        faces={v: faces[v] for v in images if v in faces},
        second_look=frozenset(missed) - set(left_out),
        left_out=left_out,
    )
