"""Fitting the generic head to the photographs (§2.2 scattered-data interpolation, §2.3 refinement)."""

from facesynth.fit.evaluate import face_error_mm
from facesynth.fit.pipeline import FitResult, FitStage, fit_annotations
from facesynth.fit.rbf import KERNELS, RBFInterpolant, fit_rbf, merge_coincident
from facesynth.fit.rigid import rigidify
from facesynth.fit.stereo import (
    StereoPoints,
    StereoRefinement,
    StereoRefineOptions,
    refine_with_stereo,
    stereo_points,
)
from facesynth.fit.triangulate import Triangulated, closest_point_on_ray, triangulate
from facesynth.fit.warp import WarpResult, warp_template

__all__ = [
    "KERNELS",
    "FitResult",
    "FitStage",
    "RBFInterpolant",
    "StereoPoints",
    "StereoRefineOptions",
    "StereoRefinement",
    "Triangulated",
    "WarpResult",
    "closest_point_on_ray",
    "face_error_mm",
    "fit_annotations",
    "fit_rbf",
    "merge_coincident",
    "refine_with_stereo",
    "rigidify",
    "stereo_points",
    "triangulate",
    "warp_template",
]
