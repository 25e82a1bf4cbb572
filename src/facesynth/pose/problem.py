"""The pose-recovery problem in array form, built from annotations and validated."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations
from facesynth.errors import DegenerateDataError, InputError, InsufficientDataError
from facesynth.geometry import planarity
from facesynth.typing import F64, I64

__all__ = ["FocalMode", "PoseProblem", "build_problem", "min_points_per_image"]

FocalMode = Literal["per-camera", "shared", "fixed"]
FOCAL_MODES: tuple[FocalMode, ...] = ("per-camera", "shared", "fixed")

# Thickness (smallest / largest singular value) below which marked points count as coplanar.
COPLANAR_THRESHOLD = 0.02


def min_points_per_image(focal_mode: FocalMode) -> int:
    """Points an image needs: 4 when its focal length is unknown (7 unknowns), else 3 (6)."""
    return 4 if focal_mode == "per-camera" else 3


@dataclass(frozen=True, eq=False)
class PoseProblem:
    """Observations of 3D feature points in K images, in arrays.

    Attributes:
        image_names: (K,) names, in annotation order.
        width, height: (K,) int64 image sizes.
        cx, cy: (K,) float64 principal points (image centres).
        azimuth_deg, elevation_deg: (K,) float64 view hints.
        focal_known: (K,) float64 known focal lengths, NaN where unknown.
        vertex_ids: (P,) int64 template vertex of each 3D point.
        initial_points: (P, 3) float64 rough 3D positions (the template's).
        obs_cam, obs_pt: (M,) int64 camera and point of each observation.
        obs_xy: (M, 2) float64 observed pixel positions.
    """

    image_names: tuple[str, ...]
    width: I64
    height: I64
    cx: F64
    cy: F64
    azimuth_deg: F64
    elevation_deg: F64
    focal_known: F64
    vertex_ids: I64
    initial_points: F64
    obs_cam: I64
    obs_pt: I64
    obs_xy: F64

    @property
    def n_cameras(self) -> int:
        return len(self.image_names)

    @property
    def n_points(self) -> int:
        return len(self.vertex_ids)

    @property
    def n_obs(self) -> int:
        return len(self.obs_cam)

    def views_per_point(self) -> I64:
        return np.bincount(self.obs_pt, minlength=self.n_points)

    def points_per_camera(self) -> I64:
        return np.bincount(self.obs_cam, minlength=self.n_cameras)

    def centred_xy(self) -> F64:
        """(M, 2) observations relative to each image's principal point (the paper's origin)."""
        return self.obs_xy - np.stack([self.cx[self.obs_cam], self.cy[self.obs_cam]], axis=1)


def build_problem(
    annotations: Annotations,
    template_vertices: F64,
    *,
    focal_mode: FocalMode = "per-camera",
    use: Literal["pose", "refine", "all"] = "pose",
) -> PoseProblem:
    """Collect the points of ``annotations`` with the given ``use`` into a :class:`PoseProblem`.

    Preconditions checked here, each with an error naming what is wrong:

    * at least 2 images carry points (:class:`InsufficientDataError`);
    * every image carries enough points for its unknowns, see :func:`min_points_per_image`
      (:class:`InsufficientDataError` naming the image);
    * vertex ids exist in the template (:class:`AnnotationError`);
    * the marked vertices are not coplanar on the template (:class:`DegenerateDataError`).

    Images that carry no point at all are left out of the problem (they get no camera), unless
    that leaves fewer than 2.
    """
    if focal_mode not in FOCAL_MODES:
        raise InputError(f"focal_mode: expected one of {FOCAL_MODES}, got {focal_mode!r}")
    template_vertices = np.asarray(template_vertices, dtype=np.float64)
    annotations.check_vertices(len(template_vertices))
    points = [p for p in annotations.points if use == "all" or p.use == use]
    names_all = list(annotations.images)
    used_names = [n for n in names_all if any(n in p.at for p in points)]
    if len(used_names) < 2:
        raise InsufficientDataError(
            f"pose recovery needs marked points in at least 2 images; "
            f"{len(used_names)} of the {len(names_all)} images carry {use!r} points"
        )
    cam_index = {n: k for k, n in enumerate(used_names)}
    points = [p for p in points if p.at]
    vertex_ids = np.array([p.vertex for p in points], dtype=np.int64)
    obs_cam: list[int] = []
    obs_pt: list[int] = []
    obs_xy: list[NDArray[np.float64]] = []
    for i, p in enumerate(points):
        for name, xy in p.at.items():
            obs_cam.append(cam_index[name])
            obs_pt.append(i)
            obs_xy.append(np.asarray(xy, dtype=np.float64))
    infos = [annotations.images[n] for n in used_names]
    problem = PoseProblem(
        image_names=tuple(used_names),
        width=np.array([im.width for im in infos], dtype=np.int64),
        height=np.array([im.height for im in infos], dtype=np.int64),
        cx=np.array([(im.width - 1) / 2.0 for im in infos]),
        cy=np.array([(im.height - 1) / 2.0 for im in infos]),
        azimuth_deg=np.array([im.azimuth_deg for im in infos]),
        elevation_deg=np.array([im.elevation_deg for im in infos]),
        focal_known=np.array([np.nan if im.focal_px is None else im.focal_px for im in infos]),
        vertex_ids=vertex_ids,
        initial_points=template_vertices[vertex_ids].copy(),
        obs_cam=np.array(obs_cam, dtype=np.int64),
        obs_pt=np.array(obs_pt, dtype=np.int64),
        obs_xy=np.array(obs_xy, dtype=np.float64).reshape(-1, 2),
    )
    need = min_points_per_image(focal_mode)
    counts = problem.points_per_camera()
    for k, name in enumerate(problem.image_names):
        if counts[k] < need:
            why = "its focal length is unknown" if focal_mode == "per-camera" else "pose has 6 unknowns"
            raise InsufficientDataError(
                f"image {name!r} has {counts[k]} {use!r} point(s); at least {need} are needed because {why}"
            )
    thickness = planarity(problem.initial_points)
    if thickness < COPLANAR_THRESHOLD:
        raise DegenerateDataError(
            f"the {problem.n_points} marked vertices are coplanar on the template (thickness "
            f"{thickness:.3g} of their extent, below {COPLANAR_THRESHOLD}): cameras and focal lengths "
            "are not determined by a flat point set; mark points at different depths, such as the "
            "nose tip, eye corners and chin"
        )
    return problem
