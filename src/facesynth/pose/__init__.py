"""Pose recovery (§2.1, Appendix A): cameras and 3D feature points from marked photographs."""

from facesynth.pose.bundle import BundleInfo, bundle_adjust
from facesynth.pose.evaluate import PoseComparison, compare_poses
from facesynth.pose.photos import (
    OutlierDrop,
    PhotoPoseOptions,
    PhotoPoseResult,
    drop_outliers,
    hint_from_landmarks,
    recover_photo_pose,
)
from facesynth.pose.problem import FocalMode, PoseProblem, build_problem
from facesynth.pose.recover import recover_pose
from facesynth.pose.result import PoseFailure, PoseResult
from facesynth.pose.session import (
    CAMERA_MODELS,
    CameraModel,
    RigCamera,
    SessionPoseOptions,
    SessionPoseResult,
    recover_session_pose,
)
from facesynth.pose.track_bundle import (
    TrackBundleOptions,
    TrackBundleResult,
    TrackedExpression,
    refine_with_tracks,
)
from facesynth.pose.tracks import FeatureTracks, TrackOptions, find_tracks

__all__ = [
    "CAMERA_MODELS",
    "BundleInfo",
    "CameraModel",
    "FeatureTracks",
    "FocalMode",
    "OutlierDrop",
    "PhotoPoseOptions",
    "PhotoPoseResult",
    "PoseComparison",
    "PoseFailure",
    "PoseProblem",
    "PoseResult",
    "RigCamera",
    "SessionPoseOptions",
    "SessionPoseResult",
    "TrackBundleOptions",
    "TrackBundleResult",
    "TrackOptions",
    "TrackedExpression",
    "build_problem",
    "bundle_adjust",
    "compare_poses",
    "drop_outliers",
    "find_tracks",
    "hint_from_landmarks",
    "recover_photo_pose",
    "recover_pose",
    "recover_session_pose",
    "refine_with_tracks",
]
