"""Comparing recovered cameras with ground truth, up to the similarity gauge."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.geometry import Similarity, similarity_align
from facesynth.rotation import rotation_angle_deg
from facesynth.typing import F64

__all__ = ["PoseComparison", "compare_poses"]


@dataclass(frozen=True)
class PoseComparison:
    """Errors of recovered cameras against the truth, after a similarity alignment of the world.

    Attributes:
        alignment: the similarity taking the recovered world onto the true one (fitted on the
            3D points both share).
        rotation_error_deg: image name -> angle of ``R_est R_true^T`` after alignment.
        focal_error: image name -> ``|f_est / f_true - 1|``.
        centre_error: image name -> distance between aligned and true camera centres (world units).
        point_rms: RMS distance between aligned and true 3D points (world units).
    """

    alignment: Similarity
    rotation_error_deg: dict[str, float]
    focal_error: dict[str, float]
    centre_error: dict[str, float]
    point_rms: float


def compare_poses(
    cameras: Mapping[str, Camera],
    points: Mapping[int, F64],
    true_cameras: Mapping[str, Camera],
    true_points: Mapping[int, F64],
    align_on: Iterable[int] | None = None,
) -> PoseComparison:
    """Align the recovered world to the true one on shared points, then compare cameras.

    Args:
        align_on: vertex ids to fit the alignment on (default: all shared points). Pass the
            points seen in two or more views: a single-view point's depth is not measured.
    """
    shared = sorted(set(points) & set(true_points))
    if align_on is not None:
        wanted = set(align_on)
        shared = [v for v in shared if v in wanted]
    if len(shared) < 3:
        raise InputError(f"comparison needs at least 3 points known in both, got {len(shared)}")
    est = np.array([points[v] for v in shared])
    true = np.array([true_points[v] for v in shared])
    sim = similarity_align(est, true)
    rot: dict[str, float] = {}
    foc: dict[str, float] = {}
    cen: dict[str, float] = {}
    for name, cam in cameras.items():
        if name not in true_cameras:
            raise InputError(f"camera {name!r} has no true counterpart")
        aligned = cam.transformed(sim.scale, sim.R, sim.t)
        truth = true_cameras[name]
        rot[name] = float(rotation_angle_deg(aligned.R, truth.R))
        foc[name] = abs(cam.f / truth.f - 1.0)
        cen[name] = float(np.linalg.norm(aligned.centre - truth.centre))
    # Point error over the alignment points.
    point_rms = float(np.sqrt(np.mean(np.sum((sim.apply(est) - true) ** 2, axis=1))))
    return PoseComparison(sim, rot, foc, cen, point_rms)
