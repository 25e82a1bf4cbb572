"""Automatic landmarks: detection, consistency across views, transfer between expressions."""

from facesynth.landmarks.annotate import (
    ViewConsistency,
    consistent_views,
    landmark_annotations,
    reference_view,
    scaled_window,
)
from facesynth.landmarks.detect import (
    FaceDetection,
    ViewDetections,
    detect_faces,
    detect_landmarks,
    detect_views,
    landmark_model_path,
    landmarks_in_box,
)
from facesynth.landmarks.ncc import PointMatches, load_grays, match_points, to_gray
from facesynth.landmarks.transfer import (
    TransferredMark,
    TransferResult,
    transfer_annotations,
    transfer_window,
)

__all__ = [
    "FaceDetection",
    "PointMatches",
    "TransferResult",
    "TransferredMark",
    "ViewConsistency",
    "ViewDetections",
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
    "scaled_window",
    "to_gray",
    "transfer_annotations",
    "transfer_window",
]
