"""Shared helpers for pose tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from facesynth.pose import PoseComparison, PoseResult, compare_poses, recover_pose
from facesynth.synth import SyntheticScene, make_scene


def scene_for(mode: str, seed: int, **kwargs: Any) -> SyntheticScene:
    """A scene whose cameras suit the focal mode (one focal length for all when shared)."""
    if mode == "shared":
        kwargs.setdefault("focal_range", (1800.0, 1800.0))
    return make_scene(seed, **kwargs)


def solve(scene: SyntheticScene, mode: str = "per-camera", **kwargs: Any) -> PoseResult:
    known = {n: c.f for n, c in scene.truth.cameras.items()} if mode == "fixed" else None
    return recover_pose(scene.annotations, focal_mode=mode, known_focal_px=known, **kwargs)  # type: ignore[arg-type]


def compare(result: PoseResult, scene: SyntheticScene) -> PoseComparison:
    return compare_poses(
        result.cameras,
        result.points,
        scene.truth.cameras,
        scene.truth.points,
        result.multi_view_points(),
    )


def max_reprojection_of_truth(result: PoseResult, scene: SyntheticScene, cmp: PoseComparison) -> float:
    """Largest pixel distance between the true points seen through the recovered cameras and the
    true cameras' images of them, after mapping the true world into the recovered one."""
    inv_scale = 1.0 / cmp.alignment.scale
    worst = 0.0
    ids = result.multi_view_points()
    true_pts = np.array([scene.truth.points[v] for v in ids])
    # recovered = alignment^-1(true)
    in_recovered = inv_scale * (true_pts - cmp.alignment.t) @ cmp.alignment.R
    for name, cam in result.cameras.items():
        a = cam.project(in_recovered)
        b = scene.truth.cameras[name].project(true_pts)
        worst = max(worst, float(np.nanmax(np.linalg.norm(a - b, axis=1))))
    return worst
