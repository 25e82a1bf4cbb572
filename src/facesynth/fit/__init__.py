"""Fitting the generic head to the photographs (§2.2 scattered-data interpolation, §2.3 refinement,
and the head's outline against person masks)."""

from facesynth.fit.evaluate import face_error_mm
from facesynth.fit.eyelids import LidSeating, lids_inside, seat_eyelids
from facesynth.fit.pipeline import FitResult, FitStage, fit_annotations
from facesynth.fit.rbf import KERNELS, RBFInterpolant, fit_rbf, merge_coincident
from facesynth.fit.rigid import rigidify
from facesynth.fit.seating import Seated, seat_inner_parts
from facesynth.fit.silhouette import (
    SilhouetteMarks,
    SilhouetteOptions,
    SilhouetteRefinement,
    refine_with_silhouettes,
    silhouette_iou,
    silhouette_marks,
)
from facesynth.fit.stereo import (
    StereoPoints,
    StereoRefinement,
    StereoRefineOptions,
    refine_with_stereo,
    stereo_points,
)
from facesynth.fit.teeth import InsideSeating, TeethSeating, seat_mouth_inside, seat_teeth, teeth_in_front
from facesynth.fit.triangulate import Triangulated, closest_point_on_ray, triangulate
from facesynth.fit.warp import WarpResult, warp_template

__all__ = [
    "KERNELS",
    "FitResult",
    "FitStage",
    "InsideSeating",
    "LidSeating",
    "RBFInterpolant",
    "Seated",
    "SilhouetteMarks",
    "SilhouetteOptions",
    "SilhouetteRefinement",
    "StereoPoints",
    "StereoRefineOptions",
    "StereoRefinement",
    "TeethSeating",
    "Triangulated",
    "WarpResult",
    "closest_point_on_ray",
    "face_error_mm",
    "fit_annotations",
    "fit_rbf",
    "lids_inside",
    "merge_coincident",
    "refine_with_silhouettes",
    "refine_with_stereo",
    "rigidify",
    "seat_eyelids",
    "seat_inner_parts",
    "seat_mouth_inside",
    "seat_teeth",
    "silhouette_iou",
    "silhouette_marks",
    "stereo_points",
    "teeth_in_front",
    "triangulate",
    "warp_template",
]
