"""Model-based stereo: more refine points, found automatically between the photographs (§2.3).

The paper refines the fit with more points marked by hand (§2.3). Here they come from the
photographs themselves, in the manner of model-based stereo (Debevec, Taylor & Malik 1996): each
sampled vertex of the current fit is projected into the most frontal photograph; the patch there
is looked for by correlation in the neighbouring photographs, around where the current fit says
it should appear (:func:`facesynth.landmarks.ncc.match_points`); the disparity between that
prediction and the match is the fit's depth error at that vertex. Matches found with high
correlation in at least two photographs are triangulated with the recovered cameras; those that
triangulate consistently become refine points of their vertex.

What matters for the shape is that these points lie on the real surface: which vertex receives
one is only as exact as the current fit (a slide along the surface), which moves the mesh
along the surface, not off it.

:func:`refine_with_stereo` is the §2.3 refinement loop built on it: find points against the
current fit, refit with them as refine points, and again against the improved fit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations, PointAnnotation
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.fit.pipeline import FitResult, fit_annotations
from facesynth.fit.prior import expression_shape
from facesynth.fit.triangulate import triangulate_many
from facesynth.landmarks.annotate import reference_view
from facesynth.landmarks.ncc import match_points
from facesynth.template import Template, template_regions, vertex_normals
from facesynth.typing import F32, F64

__all__ = [
    "JAW_LABELS",
    "STEREO_MAX_TRIANGULATION_PX",
    "STEREO_MIN_SCORE",
    "STEREO_ROUNDS",
    "StereoPoints",
    "StereoRefineOptions",
    "StereoRefinement",
    "refine_with_stereo",
    "stereo_points",
    "stereo_sample",
]

MIN_FACING = 0.35  # cosine between a vertex normal and the direction to the camera
MIN_SCORE = 0.85
MAX_TRIANGULATION_PX = 1.5
# The refinement loop's own defaults (those of ``facesynth build``), tuned on the LPS scan rendered
# from five views (benchmarks/accuracy_scan_build.py): per-view correlation needed, triangulation
# RMS allowed, rounds of matching against the improving fit.
STEREO_MIN_SCORE = 0.8
STEREO_MAX_TRIANGULATION_PX = 2.0
STEREO_ROUNDS = 2
# The detected jawline (iBUG 0-16), dropped once stereo points are found.
JAW_LABELS = frozenset(f"ibug{i}" for i in range(17))


@dataclass(frozen=True)
class StereoPoints:
    """Matched and triangulated vertices.

    Attributes:
        at: vertex -> view -> (2,) pixel, the marks of each accepted vertex.
        points: vertex -> (3,) triangulated position.
        tried: how many vertices were sampled.
    """

    at: Mapping[int, Mapping[str, F64]]
    points: Mapping[int, F64]
    tried: int


def _order(cameras: Mapping[str, Camera], reference: str, centre: F64) -> dict[str, str]:
    """view -> the neighbouring view toward the reference, by azimuth about ``centre``."""
    az = {}
    for v, c in cameras.items():
        d = c.centre - centre
        az[v] = float(np.arctan2(d[0], d[2]))
    order = sorted(cameras, key=lambda v: az[v])
    r = order.index(reference)
    return {v: order[k + 1] if k < r else order[k - 1] for k, v in enumerate(order) if k != r}


def stereo_points(
    template: Template,
    vertices: F64,
    cameras: Mapping[str, Camera],
    grays: Mapping[str, F32],
    reference: str,
    sample: NDArray[np.int64],
    *,
    half_size: int = 8,
    search_px: int = 10,
    min_score: float = MIN_SCORE,
    max_triangulation_px: float = MAX_TRIANGULATION_PX,
) -> StereoPoints:
    """Refine points for the vertices ``sample`` of the mesh ``vertices`` (template topology).

    Args:
        cameras: the recovered cameras, by view; ``grays``: their (H, W) grey photographs.
        reference: the view patches are taken from (the most frontal).
        sample: vertex ids to try (e.g. a farthest-point sample of the face).
        half_size, search_px: correlation patch and search radius, pixels.
        min_score: correlation a match needs, per view.
        max_triangulation_px: RMS reprojection a triangulated point may have.
    """
    if reference not in cameras:
        raise InputError(f"reference: no camera {reference!r}")
    if len(cameras) < 2:
        raise InputError("cameras: stereo needs at least two views")
    V = np.asarray(vertices, dtype=np.float64)
    ids = np.asarray(sample, dtype=np.int64)
    normals = vertex_normals(V, template.triangles.astype(np.int32))
    centre = V[ids].mean(axis=0)
    parent = _order(cameras, reference, centre)

    def facing(view: str) -> NDArray[np.bool_]:
        d = cameras[view].centre - V[ids]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        out: NDArray[np.bool_] = np.einsum("ij,ij->i", d, normals[ids]) > MIN_FACING
        return out

    marks: dict[str, F64] = {
        reference: np.where(facing(reference)[:, None], cameras[reference].project(V[ids]), np.nan)
    }

    def resolve(view: str) -> None:
        if view in marks:
            return
        src = parent[view]
        resolve(src)
        out = np.full((len(ids), 2), np.nan)
        ok = np.all(np.isfinite(marks[src]), axis=1) & facing(view)
        if ok.any():
            guess = cameras[view].project(V[ids[ok]])
            m = match_points(
                grays[src], marks[src][ok], grays[view], guess, half_size=half_size, search_px=search_px
            )
            good = m.score >= min_score
            rows = np.nonzero(ok)[0][good]
            out[rows] = m.xy[good]
        marks[view] = out

    for view in cameras:
        resolve(view)
    at: dict[int, dict[str, F64]] = {}
    points: dict[int, F64] = {}
    views = list(cameras)
    pixels = np.stack([marks[w] for w in views], axis=1)  # (N, K, 2), NaN where not matched
    tri = triangulate_many([cameras[w] for w in views], pixels)
    with np.errstate(invalid="ignore"):
        keep = tri.ok & (tri.rms_px <= max_triangulation_px)
    for k in np.nonzero(keep)[0]:
        v = int(ids[k])
        at[v] = {w: pixels[k, j] for j, w in enumerate(views) if np.all(np.isfinite(pixels[k, j]))}
        points[v] = tri.point[k]
    return StereoPoints(at=at, points=points, tried=len(ids))


def stereo_sample(n: int) -> NDArray[np.int64]:
    """``n`` vertices of the narrow face (ICT 0-6705), the same every time (seed 0), sorted;
    all of them when ``n`` is larger."""
    face = np.arange(*template_regions()["narrow_face"], dtype=np.int64)
    rng = np.random.default_rng(0)
    out: NDArray[np.int64] = np.sort(rng.choice(face, size=min(n, len(face)), replace=False))
    return out


@dataclass(frozen=True)
class StereoRefineOptions:
    """How :func:`refine_with_stereo` looks for points and refits.

    Attributes:
        points: narrow-face vertices tried (:func:`stereo_sample`), >= 1.
        rounds: rounds of matching against the improving fit, >= 1.
        min_score: correlation a match needs, per view.
        max_triangulation_px: RMS reprojection a triangulated point may have.
        half_size_per_1024, min_half_size: the correlation patch's half size is
            ``max(min_half_size, round(half_size_per_1024 * side / 1024))`` pixels, ``side`` the
            longest image side, so the patch covers the same part of the face at any resolution.
        search_per_1024, min_search_px: the search radius, likewise.
        drop_labels: labels of marks left out once stereo points are found (the jawline).
        smoothing, prior: passed to :func:`facesynth.fit.fit_annotations` for each refit.
    """

    points: int
    rounds: int = STEREO_ROUNDS
    min_score: float = STEREO_MIN_SCORE
    max_triangulation_px: float = STEREO_MAX_TRIANGULATION_PX
    half_size_per_1024: float = 7.0
    min_half_size: int = 4
    search_per_1024: float = 12.0
    min_search_px: int = 6
    drop_labels: frozenset[str] = JAW_LABELS
    smoothing: float = 0.0
    prior: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.points < 1:
            raise InputError(f"points: expected at least 1 vertex to try, got {self.points}")
        if self.rounds < 1:
            raise InputError(f"rounds: expected at least 1 round, got {self.rounds}")

    def windows(self, side: int) -> tuple[int, int]:
        """(half_size, search_px) for images whose longest side is ``side`` pixels."""
        half = max(self.min_half_size, round(self.half_size_per_1024 * side / 1024))
        search = max(self.min_search_px, round(self.search_per_1024 * side / 1024))
        return half, search


@dataclass(frozen=True, eq=False)
class StereoRefinement:
    """The fit refined with model-based stereo points.

    Attributes:
        fit: the last round's fit.
        annotations: what it was fitted to: the marks less ``drop_labels``, plus one ``refine``
            point labelled ``stereo{vertex}`` per vertex found in the last round.
        stereo_points: the stereo points of the last round (vertices already marked left out).
        points_per_round: the same count for each round.
        found: the last round's matches.
    """

    fit: FitResult
    annotations: Annotations
    stereo_points: int
    points_per_round: tuple[int, ...]
    found: StereoPoints


def refine_with_stereo(
    annotations: Annotations,
    cameras: CameraSet,
    template: Template,
    grays: Mapping[str, F32],
    start: FitResult,
    options: StereoRefineOptions,
) -> StereoRefinement:
    """§2.3 refinement with points found between the photographs (model-based stereo).

    Each round matches the sampled vertices of the current fit (first ``start``) between the
    photographs (:func:`stereo_points`, patches from the most frontal view by its hint), makes
    every match of a vertex not already marked a ``refine`` point, and refits
    (:func:`facesynth.fit.fit_annotations`, one refinement). The detected jawline is dropped
    then: it follows the silhouette, and on a face the detector reads poorly (a bald head,
    closed eyes) it wanders onto the ears, while the stereo points cover the cheeks and chin
    where they really are.

    Args:
        annotations: the marks ``start`` was fitted to (image sizes and hints are read from it).
        cameras: the recovered cameras (held fixed).
        grays: view -> (H, W) float32 grey photograph, for every camera.
        start: the fit to refine, e.g. ``fit_annotations(annotations, cameras, template)``.
            Its expression modes, when it fitted any, are kept through the refits.

    Raises:
        InputError: a camera without a grey photograph, fewer than two views; as
            :func:`facesynth.fit.fit_annotations`.
    """
    missing = [v for v in cameras.cameras if v not in grays]
    if missing:
        raise InputError(f"grays: no grey photograph for view(s) {missing}")
    base_points = tuple(p for p in annotations.points if p.label not in options.drop_labels)
    used = {p.vertex for p in base_points}
    sample = stereo_sample(options.points)
    ref = reference_view(annotations.images)
    side = max(max(i.width, i.height) for i in annotations.images.values())
    half_size, search_px = options.windows(side)
    result = start
    counts: list[int] = []
    refined = annotations
    found: StereoPoints | None = None
    # The expression modes are fitted to the marks only (``start``'s) and held through the
    # refits, which add identity modes on top: thousands of stereo points, each a few pixels
    # off, otherwise drive tens of expression shapes to their bounds.
    refit_prior, refit_base = options.prior, None
    if "expression" in options.prior and start.prior is not None:
        refit_prior = tuple(m for m in options.prior if m != "expression")
        refit_base = expression_shape(template, start.prior)
    for _ in range(options.rounds):
        found = stereo_points(
            template,
            result.vertices,
            cameras.cameras,
            grays,
            ref,
            sample,
            half_size=half_size,
            search_px=search_px,
            min_score=options.min_score,
            max_triangulation_px=options.max_triangulation_px,
        )
        extra = tuple(
            PointAnnotation(vertex=v, at=dict(at), use="refine", label=f"stereo{v}")
            for v, at in found.at.items()
            if v not in used
        )
        counts.append(len(extra))
        refined = replace(annotations, points=base_points + extra)
        result = fit_annotations(
            refined,
            cameras,
            template,
            smoothing=options.smoothing,
            prior=refit_prior,
            prior_base=refit_base,
            refinements=1,
        )
    assert found is not None  # options.rounds >= 1
    if refit_base is not None and start.prior is not None and result.prior is not None:
        # The refit's prior holds the identity it fitted; the expression it was added to is
        # the marks', kept with it so that a later refinement from this fit keeps it too.
        held = {n: c for n, c in start.prior.coefficients.items() if not n.startswith("identity")}
        result = replace(
            result, prior=replace(result.prior, coefficients={**held, **result.prior.coefficients})
        )
    return StereoRefinement(
        fit=result,
        annotations=refined,
        stereo_points=counts[-1],
        points_per_round=tuple(counts),
        found=found,
    )
