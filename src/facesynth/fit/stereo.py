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
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit.triangulate import triangulate
from facesynth.landmarks.ncc import match_points
from facesynth.template import Template, vertex_normals

__all__ = ["StereoPoints", "stereo_points"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
MIN_FACING = 0.35  # cosine between a vertex normal and the direction to the camera
MIN_SCORE = 0.85
MAX_TRIANGULATION_PX = 1.5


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
    for k, v in enumerate(ids.tolist()):
        seen = {w: marks[w][k] for w in views if np.all(np.isfinite(marks[w][k]))}
        if len(seen) < 2:
            continue
        try:
            tri = triangulate([cameras[w] for w in seen], np.array(list(seen.values())), name=f"vertex {v}")
        except DegenerateDataError:
            continue
        if tri.rms_px <= max_triangulation_px:
            at[v] = seen
            points[v] = tri.point
    return StereoPoints(at=at, points=points, tried=len(ids))
