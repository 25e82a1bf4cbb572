"""Shared helpers for pose tests."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.images import Photo
from facesynth.pose import PoseComparison, PoseResult, compare_poses, recover_pose
from facesynth.render import render_textured
from facesynth.synth import SyntheticScene, make_scene
from facesynth.synth.scan import load_lps_head, lps_camera

GREEN = (0.0, 1.0, 0.0)


def render_lps(
    az: float, el: float, size: int, background: tuple[float, float, float] = GREEN
) -> tuple[Photo, NDArray[np.bool_]]:
    """The LPS scan rendered from (azimuth, elevation) over a plain ``background``, named
    ``az+NN``, with its true camera; and where the scan covers the picture."""
    mesh, texture = load_lps_head()
    cam = lps_camera(az, el, size)
    image, cover = render_textured(cam, mesh, texture, supersample=2)
    image = np.where(cover[..., None] > 0.5, image, np.array(background))
    return Photo(name=f"az{az:+.0f}", camera=cam, image=image.astype(np.float32)), cover > 0.5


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
