"""On-disk projects: ``PROJECT/project.json`` (``facesynth/project@1``).

The files beside it (photographs, expression folders, the subject) are laid out by
:mod:`facesynth.project.layout`.

Document::

    {"format": "facesynth/project@1", "subject": "subject1", "template": "ict-facekit",
     "neutral": "neutral", "calibration": "calibration.json",
     "settings": {"focal_mode": "per-camera", "texture_size": 1024, ...},
     "expressions": {"neutral": {"photos": {"left": {"path": "photos/neutral/left.jpg",
                                                     "azimuth_deg": -20}}}}}

Every save is atomic; loading validates every field and names what is wrong; a document of a
later version is refused with a message saying so.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, get_args

from facesynth.errors import NotFoundError, ProjectError
from facesynth.fileio import atomic_write_json
from facesynth.landmarks.detect import (
    LANDMARK_CHOICES,
    FaceSelect,
    LandmarkChoice,
    LandmarkModel,
    check_face_select,
    resolve_landmark_model,
)
from facesynth.pose.problem import FocalMode
from facesynth.pose.session import CAMERA_MODELS, CameraModel
from facesynth.project.layout import PROJECT_FILE, ExpressionFolder, ProjectFiles
from facesynth.texture.atlas import BLENDS, TextureBlend

__all__ = [
    "PROJECT_FILE",
    "PROJECT_FORMAT",
    "BuildSettings",
    "ExpressionEntry",
    "PhotoEntry",
    "Project",
    "load_project",
    "save_project",
]

PROJECT_FORMAT = "facesynth/project@1"
PROJECT_VERSION = 1
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_name(name: str, what: str) -> str:
    """``name`` if it is usable as a folder and JSON key (letters, digits, ``_ . -``)."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ProjectError(
            f"{what}: {name!r} is not a usable name (letters, digits, '_', '.', '-'; at most 64, "
            "starting with a letter or digit)"
        )
    return name


@dataclass(frozen=True)
class PhotoEntry:
    """One photograph of an expression.

    Attributes:
        name: the view's name (the file's stem); photographs of the same camera in different
            expressions share it.
        path: the file, relative to the project folder.
        azimuth_deg, elevation_deg: the view hint (DESIGN.md), or None to estimate it from the
            photograph's landmarks (a resection against the template).
    """

    name: str
    path: str
    azimuth_deg: float | None = None
    elevation_deg: float | None = None

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"path": self.path}
        if self.azimuth_deg is not None:
            doc["azimuth_deg"] = self.azimuth_deg
        if self.elevation_deg is not None:
            doc["elevation_deg"] = self.elevation_deg
        return doc


@dataclass(frozen=True)
class ExpressionEntry:
    """An expression's photographs, by view name."""

    name: str
    photos: Mapping[str, PhotoEntry] = field(default_factory=dict)


@dataclass(frozen=True)
class BuildSettings:
    """How ``facesynth build`` runs.

    Attributes:
        focal_mode: pose recovery's focal lengths: ``"shared"`` (default: one camera moved
            around the person, or a rig of identical cameras) or ``"per-camera"`` (the paper's
            setting; weaker, since each focal length is then determined by one photograph's
            perspective alone). With a calibration they are known and this is ignored.
        texture_size: side of each texture, pixels.
        prior: shape modes the fit uses (default ``("identity", "expression")``: the expression
            fitted to the marks only and held while the stereo points refit the identity;
            ``("identity",)``; ``()`` for the paper's bare RBF).
        smoothing: RBF smoothing of the fit (0 interpolates exactly, as the paper does).
        face_select: which face of a photograph with several (see
            :func:`facesynth.landmarks.detect_landmarks`).
        stereo_points: face vertices tried as refine points found by correlation between the
            photographs (:mod:`facesynth.fit.stereo`); 0 turns it off.
        person_masks: cut each photograph's person from its background
            (:func:`facesynth.masks.person_mask`, saved as ``masks/VIEW.png``, replaceable by
            the user's own) so the background never gets into a texture.
        camera_model: whether the expressions were photographed with the same cameras
            (:mod:`facesynth.pose.session`): ``"per-photo"`` (default: each expression's cameras
            are recovered from its own photographs, as in the paper), ``"same-intrinsics"``
            (a photograph named ``V`` was taken with the same camera, hence focal length, in
            every expression) or ``"fixed-rig"`` (also the cameras' poses relative to each
            other are the same in every expression). The shared unknowns are then estimated
            jointly over all the expressions built together.
        texture_blend: ``"multiband"`` (default: the low frequencies blended with the paper's
            weights, the detail from the best-placed photographs), ``"select"`` (each patch of
            the surface from its best photograph alone, cross-faded at the borders: sharper from
            many photographs, a little further from a held-out view's pixels) or ``"paper"``
            (§3.2's weighted average); :func:`facesynth.texture.extract_atlas`.
        register_photos: before blending, turn and shift each photograph's camera slightly so
            that its colours agree with the others' on the fitted mesh
            (:func:`facesynth.texture.registration.register_photos`; the texture only, the
            cameras saved by the pose stage stay as they are).
        silhouettes: with person masks, pull the model's outline in every photograph onto
            the mask's outline (:func:`facesynth.fit.silhouette.refine_with_silhouettes`), so
            the skull, hair volume, ears and jaw take the person's shape; the fit stage then
            cuts the masks (from the fit to the marks) and the texture stage uses them.
        drop_occluders: where hair hangs in front of the skin in some photographs and another
            sees the skin bare, the texture takes the skin
            (:func:`facesynth.texture.occluders.reject_occluders`).
        feature_tracks: adjust the pose stage's cameras to features found in several
            photographs (:func:`facesynth.pose.refine_with_tracks`): the landmarks alone leave
            the angles between many close views and the focal length poorly determined.
        landmark_model: which model finds the landmarks (:func:`facesynth.landmarks.detect_faces`):
            ``"auto"`` (default for new projects: MediaPipe's where it is installed, dlib's
            otherwise), ``"mediapipe"`` (Apache-2.0; needs MediaPipe, see the README) or
            ``"dlib"`` (its model's training images are for non-commercial research). A project
            written before the setting existed was built with dlib's and keeps it.
    """

    focal_mode: FocalMode = "shared"
    texture_size: int = 1024
    prior: tuple[str, ...] = ("identity", "expression")
    smoothing: float = 0.01
    face_select: FaceSelect = "dominant"
    stereo_points: int = 4000
    person_masks: bool = True
    camera_model: CameraModel = "per-photo"
    texture_blend: TextureBlend = "multiband"
    register_photos: bool = True
    drop_occluders: bool = True
    silhouettes: bool = True
    feature_tracks: bool = True
    landmark_model: LandmarkChoice = "auto"

    def __post_init__(self) -> None:
        if self.focal_mode not in get_args(FocalMode) or self.focal_mode == "fixed":
            raise ProjectError(
                f"settings.focal_mode: expected 'per-camera' or 'shared', got {self.focal_mode!r}"
            )
        if not (isinstance(self.texture_size, int) and 64 <= self.texture_size <= 8192):
            raise ProjectError(f"settings.texture_size: expected 64..8192 pixels, got {self.texture_size!r}")
        if any(p not in ("identity", "expression") for p in self.prior):
            raise ProjectError(
                f"settings.prior: expected modes among 'identity', 'expression', got {self.prior}"
            )
        if not (
            isinstance(self.smoothing, (int, float)) and math.isfinite(self.smoothing) and self.smoothing >= 0
        ):
            raise ProjectError(f"settings.smoothing: expected a number >= 0, got {self.smoothing!r}")
        if not (isinstance(self.stereo_points, int) and 0 <= self.stereo_points <= 100_000):
            raise ProjectError(
                f"settings.stereo_points: expected 0..100000 vertices, got {self.stereo_points!r}"
            )
        check_face_select(self.face_select, "settings.face_select", ProjectError)
        if self.landmark_model not in LANDMARK_CHOICES:
            raise ProjectError(
                f"settings.landmark_model: expected one of {', '.join(LANDMARK_CHOICES)}, "
                f"got {self.landmark_model!r}"
            )
        if not isinstance(self.person_masks, bool):
            raise ProjectError(f"settings.person_masks: expected true or false, got {self.person_masks!r}")
        if self.camera_model not in CAMERA_MODELS:
            raise ProjectError(
                f"settings.camera_model: expected one of {', '.join(CAMERA_MODELS)}, "
                f"got {self.camera_model!r}"
            )
        if self.texture_blend not in BLENDS:
            raise ProjectError(
                f"settings.texture_blend: expected one of {', '.join(BLENDS)}, got {self.texture_blend!r}"
            )
        if not isinstance(self.register_photos, bool):
            raise ProjectError(
                f"settings.register_photos: expected true or false, got {self.register_photos!r}"
            )
        if not isinstance(self.drop_occluders, bool):
            raise ProjectError(
                f"settings.drop_occluders: expected true or false, got {self.drop_occluders!r}"
            )
        if not isinstance(self.silhouettes, bool):
            raise ProjectError(f"settings.silhouettes: expected true or false, got {self.silhouettes!r}")
        if not isinstance(self.feature_tracks, bool):
            raise ProjectError(
                f"settings.feature_tracks: expected true or false, got {self.feature_tracks!r}"
            )

    @property
    def resolved_landmark_model(self) -> LandmarkModel:
        """The landmark model the build uses here (``"auto"`` resolved)."""
        return resolve_landmark_model(self.landmark_model)

    @property
    def fit_cuts_masks(self) -> bool:
        """Whether the fit stage cuts the person masks (for the silhouettes), not the texture stage."""
        return self.person_masks and self.silhouettes

    def to_json(self) -> dict[str, Any]:
        return {
            "focal_mode": self.focal_mode,
            "texture_size": self.texture_size,
            "prior": list(self.prior),
            "smoothing": self.smoothing,
            "face_select": self.face_select,
            "stereo_points": self.stereo_points,
            "person_masks": self.person_masks,
            "camera_model": self.camera_model,
            "texture_blend": self.texture_blend,
            "register_photos": self.register_photos,
            "drop_occluders": self.drop_occluders,
            "silhouettes": self.silhouettes,
            "feature_tracks": self.feature_tracks,
            "landmark_model": self.landmark_model,
        }


@dataclass(frozen=True)
class Project:
    """A project folder and its document.

    Attributes:
        root: the folder.
        subject: the person's name.
        expressions: name -> entry, in the order they were added.
        neutral: the expression blends start from.
        calibration: a ``facesynth/calibration@1`` file relative to ``root``, or None.
        settings: build settings.
        template: the generic head (only ``"ict-facekit"``).
    """

    root: Path
    subject: str
    expressions: Mapping[str, ExpressionEntry] = field(default_factory=dict)
    neutral: str = "neutral"
    calibration: str | None = None
    settings: BuildSettings = field(default_factory=BuildSettings)
    template: str = "ict-facekit"

    @property
    def file(self) -> Path:
        return self.files.project_file

    @property
    def files(self) -> ProjectFiles:
        """The paths of the project's files."""
        return ProjectFiles(self.root)

    def folder(self, name: str) -> ExpressionFolder:
        """The folder of expression ``name`` (its files, and reading and writing them)."""
        return self.files.expression(check_name(name, "expression"))

    def photo_path(self, photo: PhotoEntry) -> Path:
        return self.root / photo.path

    def require(self, name: str) -> ExpressionEntry:
        if name not in self.expressions:
            raise NotFoundError(
                f"expression {name!r}: not in the project (it has {sorted(self.expressions)})"
            )
        return self.expressions[name]

    def with_expression(self, entry: ExpressionEntry) -> Project:
        exprs = dict(self.expressions)
        exprs[entry.name] = entry
        return replace(self, expressions=exprs)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": PROJECT_FORMAT,
            "subject": self.subject,
            "template": self.template,
            "neutral": self.neutral,
            "calibration": self.calibration,
            "settings": self.settings.to_json(),
            "expressions": {
                name: {"photos": {v: p.to_json() for v, p in e.photos.items()}}
                for name, e in self.expressions.items()
            },
        }


def _opt_number(value: object, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProjectError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _parse(doc: dict[str, Any], root: Path, where: str) -> Project:
    subject = doc.get("subject")
    if not isinstance(subject, str) or not subject:
        raise ProjectError(f"{where}: 'subject' must be a non-empty string")
    template = doc.get("template", "ict-facekit")
    if template != "ict-facekit":
        raise ProjectError(f"{where}: template {template!r} is unknown (this facesynth has 'ict-facekit')")
    calibration = doc.get("calibration")
    if calibration is not None and not isinstance(calibration, str):
        raise ProjectError(f"{where}: 'calibration' must be a file name or null")
    s = doc.get("settings") or {}
    if not isinstance(s, dict):
        raise ProjectError(f"{where}: 'settings' must be an object")
    unknown = set(s) - set(BuildSettings().to_json())
    if unknown:
        raise ProjectError(f"{where}: settings: unknown field(s) {sorted(unknown)}")
    defaults = BuildSettings()
    prior = s.get("prior", list(defaults.prior))
    if not isinstance(prior, list) or not all(isinstance(p, str) for p in prior):
        raise ProjectError(f"{where}: settings.prior: expected a list of mode names")
    settings = BuildSettings(
        focal_mode=s.get("focal_mode", defaults.focal_mode),
        texture_size=s.get("texture_size", defaults.texture_size),
        prior=tuple(prior),
        smoothing=s.get("smoothing", defaults.smoothing),
        face_select=s.get("face_select", defaults.face_select),
        stereo_points=s.get("stereo_points", defaults.stereo_points),
        person_masks=s.get("person_masks", defaults.person_masks),
        camera_model=s.get("camera_model", defaults.camera_model),
        texture_blend=s.get("texture_blend", defaults.texture_blend),
        register_photos=s.get("register_photos", defaults.register_photos),
        drop_occluders=s.get("drop_occluders", defaults.drop_occluders),
        silhouettes=s.get("silhouettes", defaults.silhouettes),
        feature_tracks=s.get("feature_tracks", defaults.feature_tracks),
        # Written before the setting existed: built with dlib's model, which it keeps.
        landmark_model=s.get("landmark_model", "dlib"),
    )
    exprs_doc = doc.get("expressions") or {}
    if not isinstance(exprs_doc, dict):
        raise ProjectError(f"{where}: 'expressions' must be an object")
    expressions = {}
    for name, entry in exprs_doc.items():
        check_name(name, f"{where}: expressions")
        photos_doc = entry.get("photos") if isinstance(entry, dict) else None
        if not isinstance(photos_doc, dict):
            raise ProjectError(f"{where}: expressions.{name}: expected an object with 'photos'")
        photos = {}
        for view, p in photos_doc.items():
            here = f"{where}: expressions.{name}.photos.{view}"
            check_name(view, here)
            if not isinstance(p, dict) or not isinstance(p.get("path"), str):
                raise ProjectError(f"{here}: expected an object with a 'path'")
            photos[view] = PhotoEntry(
                name=view,
                path=p["path"],
                azimuth_deg=_opt_number(p.get("azimuth_deg"), f"{here}.azimuth_deg"),
                elevation_deg=_opt_number(p.get("elevation_deg"), f"{here}.elevation_deg"),
            )
        expressions[name] = ExpressionEntry(name=name, photos=photos)
    neutral = doc.get("neutral", "neutral")
    if not isinstance(neutral, str):
        raise ProjectError(f"{where}: 'neutral' must be an expression name")
    return Project(
        root=root,
        subject=subject,
        expressions=expressions,
        neutral=neutral,
        calibration=calibration,
        settings=settings,
        template=template,
    )


def load_project(root: str | os.PathLike[str]) -> Project:
    """Read and validate ``root/project.json``.

    Raises:
        ProjectError: no project there, a malformed document (the message names the field), or
            one written by a newer facesynth.
    """
    folder = Path(root)
    path = folder / PROJECT_FILE if folder.is_dir() or not folder.suffix else folder
    if not path.is_file():
        raise ProjectError(
            f"{folder}: not a facesynth project (no {PROJECT_FILE}; create one with facesynth init)"
        )
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ProjectError(f"{path}: cannot read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ProjectError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict):
        raise ProjectError(f"{path}: expected a JSON object")
    fmt = doc.get("format")
    name, _, version = str(fmt).partition("@")
    if name != "facesynth/project":
        raise ProjectError(f"{path}: format is {fmt!r}, expected {PROJECT_FORMAT!r}")
    if not version.isdigit():
        raise ProjectError(f"{path}: format version {version!r} is not a number")
    if int(version) > PROJECT_VERSION:
        raise ProjectError(
            f"{path}: written by a newer facesynth (format {fmt}; this version reads up to "
            f"{PROJECT_FORMAT}). Upgrade facesynth to open it; the file was not changed."
        )
    if int(version) < 1:
        raise ProjectError(f"{path}: unknown format version {fmt!r}")
    return _parse(doc, path.parent, str(path))


def save_project(project: Project) -> Path:
    """Write ``project.json`` atomically; returns its path."""
    project.root.mkdir(parents=True, exist_ok=True)
    atomic_write_json(project.file, project.to_json())
    return project.file
