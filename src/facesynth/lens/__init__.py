"""Lens calibration: known intrinsics and distortion, checkerboard calibration, undistortion."""

from facesynth.lens.calibration import (
    CALIBRATION_FORMAT,
    Calibration,
    Intrinsics,
    load_calibration,
    save_calibration,
    undistort_image,
    undistort_points,
)
from facesynth.lens.checkerboard import CheckerboardResult, calibrate_checkerboard, find_board

__all__ = [
    "CALIBRATION_FORMAT",
    "Calibration",
    "CheckerboardResult",
    "Intrinsics",
    "calibrate_checkerboard",
    "find_board",
    "load_calibration",
    "save_calibration",
    "undistort_image",
    "undistort_points",
]
