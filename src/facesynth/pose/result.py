"""Results of pose recovery."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.pose.bundle import BundleInfo
from facesynth.pose.problem import FocalMode

__all__ = ["PoseFailure", "PoseResult"]

FailureReason = Literal[
    "singular",
    "non_finite",
    "behind_camera",
    "not_facing",
    "poor_fit",
    "bad_hint",
    "ill_conditioned",
]
Method = Literal["paper", "lm"]


@dataclass(frozen=True)
class PoseFailure:
    """Why a solution cannot be trusted.

    Attributes:
        reason: a stable code: ``"singular"`` (a linear system had no unique solution),
            ``"non_finite"``, ``"behind_camera"`` (marked points end up behind a camera),
            ``"not_facing"`` (a camera would see its marked points from behind the head),
            ``"poor_fit"`` (reprojection error far above what marking errors explain),
            ``"bad_hint"`` (the view hint cannot be reconciled with the marks at all),
            ``"ill_conditioned"`` (a focal length is not determined by the marks).
        message: one line for a person, naming the image and what to check.
        image: the image the failure concerns, if one.
    """

    reason: FailureReason
    message: str
    image: str | None = None


@dataclass(frozen=True, eq=False)
class PoseResult:
    """Recovered cameras and 3D feature points (§2.1), in the template's frame.

    Attributes:
        cameras: image name -> Camera.
        points: template vertex id -> (3,) float64 recovered position.
        point_views: template vertex id -> number of images it was marked in; a point seen in
            one view has its depth along the ray from the template, not from the photographs.
        rms_px: RMS reprojection error over all marks, pixels.
        camera_rms_px: image name -> RMS reprojection error of that image's marks.
        method: ``"paper"`` or ``"lm"`` (the paper's method followed by bundle adjustment).
        focal_mode: how focal lengths were treated.
        paper_iterations: sweeps of the paper's five stages.
        paper_converged: whether the paper's iteration met its tolerance.
        paper_rms_px: RMS after the paper's stage.
        bundle: the bundle adjustment's report (``method="lm"`` only).
        hint_deviation_deg: image name -> angle between the hinted and recovered view direction.
        focal_std_px: image name -> standard deviation of the recovered focal length (first-order,
            for marks as noisy as the fit's RMS, at least 0.5 px); 0 for known focal lengths.
        failure: None when the solution passed every check, else why not.
    """

    cameras: dict[str, Camera]
    points: dict[int, NDArray[np.float64]]
    point_views: dict[int, int]
    rms_px: float
    camera_rms_px: dict[str, float]
    method: Method
    focal_mode: FocalMode
    paper_iterations: int
    paper_converged: bool
    paper_rms_px: float
    bundle: BundleInfo | None = None
    hint_deviation_deg: dict[str, float] = field(default_factory=dict)
    focal_std_px: dict[str, float] = field(default_factory=dict)
    failure: PoseFailure | None = None

    @property
    def k1(self) -> float:
        """Radial distortion estimated with ``estimate_k1`` (0 when not estimated)."""
        return self.bundle.k1 if self.bundle is not None else 0.0

    @property
    def ok(self) -> bool:
        return self.failure is None

    @property
    def iterations(self) -> int:
        """Total iterations: paper sweeps plus bundle-adjustment Jacobian evaluations."""
        return self.paper_iterations + (self.bundle.iterations if self.bundle else 0)

    def multi_view_points(self) -> list[int]:
        """Vertex ids of the points marked in at least two images (triangulated ones)."""
        return [v for v, n in self.point_views.items() if n >= 2]

    def to_camera_set(self) -> CameraSet:
        """The result as a ``facesynth/cameras@1`` document."""
        extra: dict[str, object] = {
            "method": self.method,
            "focal_mode": self.focal_mode,
            "iterations": self.iterations,
        }
        if self.k1:
            extra["k1"] = self.k1  # the cameras are pinholes for marks undistorted by it
        return CameraSet(cameras=self.cameras, points=self.points, rms_px=self.rms_px, extra=extra)
