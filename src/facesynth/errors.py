"""Exception types of facesynth.

Every error facesynth raises on purpose derives from :class:`FacesynthError`. Errors caused by
what the caller passed (a bad file, an argument out of range, data too degenerate to solve) also
derive from :class:`ValueError`, so generic ``except ValueError`` handlers keep working.
"""

from __future__ import annotations

__all__ = [
    "AnnotationError",
    "CameraError",
    "DataRootError",
    "DegenerateDataError",
    "DetectionError",
    "FacesynthError",
    "FormatError",
    "InputError",
    "InsufficientDataError",
    "MissingDependencyError",
    "NoFaceError",
    "NotFoundError",
    "ProjectError",
    "StaleRigError",
    "TemplateError",
]


class FacesynthError(Exception):
    """Base class of every error raised by facesynth."""


class InputError(FacesynthError, ValueError):
    """The caller passed something facesynth cannot use; the message names the argument."""


class FormatError(InputError):
    """A file is not in the expected format, or has an unknown format version."""


class AnnotationError(InputError):
    """An annotations document is inconsistent (unknown image, bad point, NaN, ...)."""


class CameraError(InputError):
    """A camera's parameters are invalid (non-rotation R, non-positive focal length, ...)."""


class InsufficientDataError(InputError):
    """There is too little data to solve the problem (too few views, too few points)."""


class DegenerateDataError(InputError):
    """The data is present but degenerate (coplanar points, collinear centres, ...)."""


class TemplateError(FacesynthError):
    """The head template's files are missing or malformed."""


class DataRootError(FacesynthError):
    """The shared data root (``FACESYNTH_SHARED``) does not hold the expected files."""


class DetectionError(InputError):
    """Automatic landmark detection cannot give one face in a photograph (none, or several)."""


class NoFaceError(DetectionError):
    """The face detector finds no face at all in a photograph."""


class ProjectError(InputError):
    """A project directory is missing, malformed, or written by a newer facesynth."""


class NotFoundError(ProjectError):
    """Something a request names (an expression, a camera view) is not in the project."""


class StaleRigError(ProjectError):
    """A project's rig was made from an earlier build of its neutral (make the rig again)."""


class MissingDependencyError(FacesynthError):
    """An optional dependency a feature needs is not installed; the message says what to install."""
