"""Projects on disk and ``facesynth build``: photographs to a textured, animatable Subject."""

from facesynth.project.build import STAGES, BuildReport, StageOutcome, build_project, write_subject
from facesynth.project.calibrate import SelfCalibration, self_calibrate
from facesynth.project.model import (
    PROJECT_FILE,
    PROJECT_FORMAT,
    BuildSettings,
    ExpressionEntry,
    PhotoEntry,
    Project,
    load_project,
    save_project,
)
from facesynth.project.setup import add_photos, init_project, remove_expression, remove_view, set_calibration

__all__ = [
    "PROJECT_FILE",
    "PROJECT_FORMAT",
    "STAGES",
    "BuildReport",
    "BuildSettings",
    "ExpressionEntry",
    "PhotoEntry",
    "Project",
    "SelfCalibration",
    "StageOutcome",
    "add_photos",
    "build_project",
    "init_project",
    "load_project",
    "remove_expression",
    "remove_view",
    "save_project",
    "self_calibrate",
    "set_calibration",
    "write_subject",
]
