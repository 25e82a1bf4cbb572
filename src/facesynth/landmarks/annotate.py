"""Automatic annotations of one expression from detected landmarks in each of its photographs.

Detected points are noisy in ways marked ones are not: the detector places each view's points
independently and draws them toward a frontal face, so one landmark is not quite the same
physical point in two views, and pose recovery (§2.1) then underestimates the angles between
the cameras (measured on the UTwente rig: 18° recovered against 19.8° true with known focal
lengths; 14–17° with unknown ones). So the points of the most frontal view are taken as the
reference and found again in every other view by correlation (:mod:`facesynth.landmarks.ncc`);
a match replaces the detection only when its correlation is high.

Which points do what (iBUG-68 numbering): the jawline (0–16) follows the face's silhouette as
the head turns, so it is no fixed surface point: it is used as ``refine`` points of the most
frontal view only (each then lies on its ray, nearest the fitted mesh; §2.3). The inner lip
contour (60–67) and the eyelids (37, 38, 40, 41, 43, 44, 46, 47) change with the expression
(and the eyelids with every blink) more than the template can follow, and a detector guesses
them on closed eyes, so they are ``refine`` too. The other 35 are ``pose`` points.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation, PointUse
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.landmarks.ncc import match_points
from facesynth.template import Template
from facesynth.template.landmarks import IBUG_JAW, IBUG_REFINE
from facesynth.typing import F32, F64

__all__ = [
    "IBUG_JAW",
    "IBUG_REFINE",
    "MIN_VIEW_SCORE",
    "ViewConsistency",
    "consistent_views",
    "landmark_annotations",
    "reference_view",
    "scaled_window",
]

# IBUG_JAW and IBUG_REFINE (the roles of the 68 points) are the template's
# (facesynth.template.landmarks); re-exported here, where they were first defined.

# A correlation peak at least this high replaces a detected point by the matched one.
MIN_VIEW_SCORE = 0.75


@dataclass(frozen=True)
class ViewConsistency:
    """Result of :func:`consistent_views`.

    Attributes:
        reference: the view whose detections were kept.
        points: view -> (68, 2) float64 points after matching.
        score: view -> (68,) float64 correlation of each matched point (1 in the reference, -1
            where not matched: jawline points, or a patch at the border or featureless).
        replaced: view -> (68,) bool, where a match replaced the detection.
        moved_px: view -> (68,) float64 how far each replaced point moved (0 elsewhere).
    """

    reference: str
    points: Mapping[str, F64]
    score: Mapping[str, F64]
    replaced: Mapping[str, NDArray[np.bool_]]
    moved_px: Mapping[str, F64]


def reference_view(images: Mapping[str, ImageInfo]) -> str:
    """The most frontal view by its hint (smallest azimuth and elevation); the first on ties."""
    if not images:
        raise InputError("images: expected at least one image")
    return min(images, key=lambda n: abs(images[n].azimuth_deg) + abs(images[n].elevation_deg))


def _chain(views: list[str], reference: str, azimuth_deg: Mapping[str, float] | None) -> dict[str, str]:
    """view -> the view it is matched from: its neighbour toward the reference in azimuth order
    (every view straight from the reference when no azimuths are given)."""
    if azimuth_deg is None:
        return {v: reference for v in views if v != reference}
    order = sorted(views, key=lambda v: azimuth_deg[v])
    r = order.index(reference)
    parent = {}
    for k, v in enumerate(order):
        if k < r:
            parent[v] = order[k + 1]
        elif k > r:
            parent[v] = order[k - 1]
    return parent


def consistent_views(
    grays: Mapping[str, F32],
    detected: Mapping[str, F64],
    reference: str,
    *,
    azimuth_deg: Mapping[str, float] | None = None,
    half_size: int = 10,
    search_px: int = 12,
    min_score: float = MIN_VIEW_SCORE,
) -> ViewConsistency:
    """Find the reference view's non-jaw landmarks again in every other view by correlation.

    With ``azimuth_deg`` (rough view directions, e.g. resections of the detections) the views
    are matched in a chain, each from its neighbour toward the reference, so that each match
    spans the smallest change of viewpoint (a patch seen 35 degrees apart no longer looks like
    itself on a nose or a closed eyelid). A point whose match fails (correlation below
    ``min_score``) is left out of that view and of the views beyond it in the chain: a detection
    that disagrees with the other views is worse than none. Left-out points are NaN.

    Args:
        grays: view -> (H, W) float32 grey photograph (:func:`facesynth.landmarks.ncc.to_gray`).
        detected: view -> (68, 2) detected points.
        reference: the view whose points are kept.
        azimuth_deg: view -> rough azimuth, for the matching order.
        half_size, search_px: correlation patch half size and search radius, pixels (sized for
            faces about 400 px wide; :func:`scaled_window` adapts them).
        min_score: correlation a match needs.
    """
    if reference not in detected:
        raise InputError(f"reference: no detections for view {reference!r}")
    missing = [v for v in detected if v not in grays]
    if missing:
        raise InputError(f"grays: no image for view(s) {missing}")
    for view, pts in detected.items():
        as_array(pts, f"detected[{view!r}]", (68, 2), dtype=None)
    if azimuth_deg is not None and set(azimuth_deg) != set(detected):
        raise InputError("azimuth_deg: expected one azimuth per view")
    ids = np.array([i for i in range(68) if i not in IBUG_JAW])
    parent = _chain(list(detected), reference, azimuth_deg)
    points: dict[str, F64] = {}
    score: dict[str, F64] = {}
    replaced: dict[str, NDArray[np.bool_]] = {}
    moved: dict[str, F64] = {}
    ref_pts = np.asarray(detected[reference], dtype=np.float64)
    points[reference] = ref_pts.copy()
    score[reference] = np.where(np.isin(np.arange(68), ids), 1.0, -1.0)
    replaced[reference] = np.zeros(68, dtype=bool)
    moved[reference] = np.zeros(68)

    def resolve(view: str) -> None:
        if view in points:
            return
        src = parent[view]
        resolve(src)
        pts = np.asarray(detected[view], dtype=np.float64)
        out = pts.copy()
        out[ids] = np.nan
        sc = np.full(68, -1.0)
        known = ids[np.all(np.isfinite(points[src][ids]), axis=1)]
        if len(known):
            m = match_points(
                grays[src],
                points[src][known],
                grays[view],
                pts[known],
                half_size=half_size,
                search_px=search_px,
            )
            sc[known] = m.score
            good = m.score >= min_score
            out[known[good]] = m.xy[good]
        rep = np.isfinite(out[:, 0]) & np.isin(np.arange(68), ids)
        points[view], score[view], replaced[view] = out, sc, rep
        moved[view] = np.where(rep, np.linalg.norm(np.nan_to_num(out - pts), axis=1), 0.0)

    for view in detected:
        resolve(view)
    return ViewConsistency(reference, points, score, replaced, moved)


def scaled_window(face_width_px: float) -> tuple[int, int]:
    """(half_size, search_px) for a face this wide: 1/40 and 1/32 of its width, at least 5 and 6."""
    return max(5, round(face_width_px / 40)), max(6, round(face_width_px / 32))


def landmark_annotations(
    expression: str,
    images: Mapping[str, ImageInfo],
    points: Mapping[str, F64],
    template: Template,
    *,
    reference: str | None = None,
) -> Annotations:
    """Annotations of one expression from each view's 68 landmarks (iBUG order).

    The pose points are the 35 that are neither jawline, eyelid nor inner lip, in every view
    where they are finite (NaN: left out by :func:`consistent_views`; a pose point needs two
    views); the eyelids' and inner lip's 16 are refine points; the jawline's 17 are refine points
    of the reference view (default: :func:`reference_view`) only, since in the other views they
    mark other surface points (the silhouette moves over the face as it turns).
    """
    if set(points) != set(images):
        raise InputError(f"points: expected the views {sorted(images)}, got {sorted(points)}")
    ref = reference_view(images) if reference is None else reference
    if ref not in images:
        raise InputError(f"reference: unknown view {ref!r}")
    ids = template.landmarks68
    marks = []
    for i in range(68):
        views = [ref] if i in IBUG_JAW else list(images)
        at = {v: np.asarray(points[v][i], dtype=np.float64) for v in views}
        at = {v: xy for v, xy in at.items() if np.all(np.isfinite(xy))}  # left out by matching
        use: PointUse = "refine" if i in IBUG_REFINE else "pose"
        if not at or (use == "pose" and len(at) < 2):
            continue
        marks.append(PointAnnotation(vertex=int(ids[i]), at=at, use=use, label=f"ibug{i}"))
    return Annotations(expression=expression, images=dict(images), points=tuple(marks))
