"""The fitting pipeline: pose points, then refinement with cameras fixed (§2.2, §2.3)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.fit.curves import curve_marks
from facesynth.fit.prior import ShapePrior, fit_shape_prior
from facesynth.fit.rbf import KernelName
from facesynth.fit.triangulate import closest_point_on_ray, triangulate_many, triangulate_marks
from facesynth.fit.warp import WarpResult, warp_template
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["FitResult", "FitStage", "fit_annotations"]


@dataclass(frozen=True)
class FitStage:
    """One stage of the fit and how well its mesh explains the marks.

    Attributes:
        name: ``"template"``, ``"pose points"``, ``"refinement 1"``, ...
        constraints: number of constrained vertices in the warp.
        reprojection_rms_px: RMS distance between every marked point (pose and refine) and the
            stage's mesh vertex projected into the same image.
        triangulation_rms_px: RMS reprojection error of the triangulated refine points (0 when
            the stage triangulated nothing).
        single_view: refine points seen in one view, placed on their ray nearest the mesh.
        curve_points: constraints that came from drawn curves.
    """

    name: str
    constraints: int
    reprojection_rms_px: float
    triangulation_rms_px: float = 0.0
    single_view: int = 0
    curve_points: int = 0


@dataclass(frozen=True, eq=False)
class FitResult:
    """A fitted head mesh (template topology) and the history of the fit.

    Attributes:
        vertices: (V, 3) float64 the fitted mesh.
        targets: vertex id -> (3,) the 3D positions it was fitted to.
        stages: per-stage report, first the untouched template.
        warp: the last warp.
        prior: the shape modes the last warp started from, when a prior was fitted.
    """

    vertices: F64
    targets: dict[int, F64]
    stages: list[FitStage] = field(default_factory=list)
    warp: WarpResult | None = None
    prior: ShapePrior | None = None


def reprojection_rms(vertices: F64, annotations: Annotations, cameras: Mapping[str, Camera]) -> float:
    """RMS distance (px) between every marked point and its vertex of ``vertices`` projected
    into the same image (0 without marks)."""
    by_image: dict[str, tuple[list[int], list[F64]]] = {}
    for p in annotations.points:
        for name, xy in p.at.items():
            if name in cameras:
                ids, xys = by_image.setdefault(name, ([], []))
                ids.append(p.vertex)
                xys.append(np.asarray(xy, dtype=np.float64))
    squares = [
        np.sum((cameras[name].project(vertices[ids]) - np.array(xys)) ** 2, axis=1)
        for name, (ids, xys) in by_image.items()
    ]
    return float(np.sqrt(np.mean(np.concatenate(squares)))) if squares else 0.0


def _curve_marks(
    annotations: Annotations,
    cams: Mapping[str, Camera],
    template: Template,
    vertices: F64,
    skip: set[int],
    slide: bool,
) -> list[tuple[str, int, dict[str, F64]]]:
    """Per polyline vertex, its marks from every drawn curve: (name, vertex, image -> pixel)."""
    per_vertex: dict[int, dict[str, F64]] = {}
    for curve in annotations.curves:
        ids = template.polyline(curve.polyline)
        for image, drawn in curve.at.items():
            label = f"curve {curve.polyline!r} in {image!r}"
            run, xy = curve_marks(drawn, cams[image], vertices[ids], name=label, slide=slide)
            for v, mark in zip(ids[run].tolist(), xy, strict=True):
                if v not in skip:
                    per_vertex.setdefault(v, {})[image] = mark
    return [(f"curve vertex {v}", v, at) for v, at in per_vertex.items()]


def fit_annotations(
    annotations: Annotations,
    cameras: CameraSet,
    template: Template,
    *,
    kernel: KernelName = "paper",
    smoothing: float = 0.0,
    rigid: bool = True,
    refinements: int = 1,
    prior: Sequence[str] = (),
    prior_base: F64 | None = None,
) -> FitResult:
    """Fit the template to the pose points, then refine with every ``refine`` point (§2.3).

    The pose points' 3D positions come from ``cameras.points`` (pose recovery's output) where
    given, else they are triangulated with the cameras. Each refinement triangulates every
    ``refine`` point seen in two or more views (nearest point to the rays); a point seen in one
    view is placed on its ray nearest the current mesh's vertex, so repeating the refinement
    (``refinements > 1``) moves those points with the improving mesh. Then the interpolation is
    re-run with all constraints.

    With ``prior`` (``("identity",)`` or ``("identity", "expression")``), each stage first
    fits the template's shape modes to its 3D points (:func:`facesynth.fit.prior.fit_shape_prior`)
    and warps that model instead of the bare template (beyond the paper); ``prior_base`` (V, 3)
    is the shape those modes are added to, when not the template's.

    Drawn curves (``annotations.curves``) are turned into one mark per polyline vertex per
    image (:func:`facesynth.fit.curves.curve_marks`, arc length measured on the current mesh's
    projection) and then treated like refine points; a vertex marked as a point keeps the point.

    Raises:
        InputError: an image has no camera, a marked vertex is out of range, no pose point, an
            unknown polyline name, a curve with fewer than 2 points.
        DegenerateDataError: a refine point's rays are parallel.
    """
    annotations.check_vertices(template.n_vertices)
    if refinements < 0:
        raise InputError(f"refinements: expected a count >= 0, got {refinements}")
    cams = cameras.cameras
    pose_pts = annotations.points_for("pose")
    if not pose_pts:
        raise InputError("annotations: no 'pose' points to fit the template to")
    targets: dict[int, F64] = {}
    for p in pose_pts:
        if p.vertex in cameras.points:
            targets[p.vertex] = np.asarray(cameras.points[p.vertex], dtype=np.float64)
        elif len(p.at) >= 2:
            targets[p.vertex] = triangulate_marks(cams, p.at, name=f"pose point {p.vertex}").point
    stages = [FitStage("template", 0, reprojection_rms(template.vertices, annotations, cams))]

    fitted: list[ShapePrior] = []

    def warp_to(points: dict[int, F64]) -> WarpResult:
        base = prior_base
        if prior:
            fitted[:] = [fit_shape_prior(template, points, modes=prior, base=prior_base)]
            base = fitted[0].vertices
        return warp_template(
            template, points, kernel=kernel, smoothing=smoothing, rigid=rigid, base_vertices=base
        )

    warp = warp_to(targets)
    stages.append(FitStage("pose points", len(targets), reprojection_rms(warp.vertices, annotations, cams)))
    refine_pts = annotations.points_for("refine")
    for curve in annotations.curves:
        template.polyline(curve.polyline)  # unknown names fail before any work
        missing = [k for k in curve.at if k not in cams]
        if missing:
            raise InputError(f"curve {curve.polyline!r}: no camera for image(s) {missing}")
    final_targets = targets
    has_refinement = bool(refine_pts or annotations.curves)
    for round_ in range(1, refinements + 1 if has_refinement else 1):
        all_targets = dict(targets)
        tri_err: list[float] = []
        single = 0
        marks = [(f"refine point {p.vertex}", p.vertex, dict(p.at)) for p in refine_pts]
        from_curves = _curve_marks(
            annotations,
            cams,
            template,
            warp.vertices,
            skip=set(all_targets) | {p.vertex for p in refine_pts},
            slide=round_ > 1,
        )
        marks += from_curves
        # Marks seen in the same photographs are triangulated together (the stereo points:
        # thousands, one at a time a third of the fit's time).
        groups: dict[tuple[str, ...], list[tuple[str, int, dict[str, F64]]]] = {}
        for name, vertex, at in marks:
            missing = [k for k in at if k not in cams]
            if missing:
                raise InputError(f"{name}: no camera for image(s) {missing} (cameras: {sorted(cams)})")
            if len(at) == 1:
                ((image, xy),) = at.items()
                all_targets[vertex] = closest_point_on_ray(cams[image], xy, warp.vertices[vertex])
                single += 1
            else:
                groups.setdefault(tuple(at), []).append((name, vertex, at))
        for images, group in groups.items():
            pixels = np.array([[seen[k] for k in images] for _, _, seen in group], dtype=np.float64)
            t = triangulate_many([cams[k] for k in images], pixels)
            for (name, vertex, seen), ok, point, rms in zip(group, t.ok, t.point, t.rms_px, strict=True):
                if not ok:
                    triangulate_marks(cams, seen, name=name)  # raises, saying why
                all_targets[vertex] = point
                tri_err.append(float(rms))
        warp = warp_to(all_targets)
        stages.append(
            FitStage(
                f"refinement {round_}",
                len(all_targets),
                reprojection_rms(warp.vertices, annotations, cams),
                float(np.sqrt(np.mean(np.square(tri_err)))) if tri_err else 0.0,
                single,
                len(from_curves),
            )
        )
        final_targets = all_targets
    return FitResult(
        vertices=warp.vertices,
        targets=final_targets,
        stages=stages,
        warp=warp,
        prior=fitted[0] if fitted else None,
    )
