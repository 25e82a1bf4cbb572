"""Automatic landmarks: detection, consistency across views, transfer between expressions."""

from facesynth.landmarks.annotate import (
    ViewConsistency,
    consistent_views,
    landmark_annotations,
    reference_view,
    scaled_window,
)
from facesynth.landmarks.detect import (
    LANDMARK_CHOICES,
    LANDMARK_MODELS,
    FaceDetection,
    LandmarkChoice,
    LandmarkModel,
    ViewDetections,
    check_landmark_model,
    detect_faces,
    detect_landmarks,
    detect_views,
    landmark_model_path,
    landmarks_in_box,
    resolve_landmark_model,
)
from facesynth.landmarks.ncc import PointMatches, load_grays, match_points, to_gray
from facesynth.landmarks.transfer import (
    TransferredMark,
    TransferResult,
    transfer_annotations,
    transfer_window,
)

__all__ = [
    "LANDMARK_CHOICES",
    "LANDMARK_MODELS",
    "FaceDetection",
    "LandmarkChoice",
    "LandmarkModel",
    "PointMatches",
    "TransferResult",
    "TransferredMark",
    "ViewConsistency",
    "ViewDetections",
    "check_landmark_model",
    "consistent_views",
    "detect_faces",
    "detect_landmarks",
    "detect_views",
    "landmark_annotations",
    "landmark_model_path",
    "landmarks_in_box",
    "load_grays",
    "match_points",
    "reference_view",
    "resolve_landmark_model",
    "scaled_window",
    "to_gray",
    "transfer_annotations",
    "transfer_window",
]
