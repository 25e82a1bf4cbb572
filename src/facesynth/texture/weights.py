"""Weight maps (§3.1): self-occlusion, feathering, positional certainty, view similarity.

The contribution of photograph k to surface point p is ``m_k(p) = F_k P_k`` (``V_k`` too for
view-dependent rendering):

* visibility: p projects in front of the depth map rendered from camera k (with a tolerance,
  as the paper does with its Z-buffer);
* ``F_k``: the binary visibility, feathered with a cubic ramp near its boundaries. Here the
  boundaries are found in photograph k's own image (the mesh's silhouette and the depth jumps
  where one part hides another, e.g. the nose before the far cheek) and the ramp follows the
  distance to them in pixels, so it is smooth on the surface whatever the texture layout;
* ``P_k = n . d_k``, the positional certainty (cosine between the normal and the direction to
  the camera), zero when back-facing.

Beyond the paper: where a photograph has a person mask (:attr:`facesynth.images.Photo.mask`),
``F_k`` is also zero on the background and ramps in from the mask's outline
(:func:`mask_feather`): wherever the head model reaches past the person's outline (the skull, the
ears) the wall behind never gets into the texture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_cdt

from facesynth.camera import Camera
from facesynth.geometry import cubic_ramp
from facesynth.render.raster import Fragments
from facesynth.typing import F64

__all__ = ["PhotoWeights", "cubic_ramp", "feather_map", "mask_feather", "photo_weights"]

# Depth tolerance of the visibility test, as a fraction of the depth.
DEPTH_TOLERANCE = 0.01
# A step between neighbouring pixels deeper than this fraction of the depth is an occlusion edge.
DEPTH_JUMP = 0.03
# Width of the feathering ramp, pixels.
RAMP_PX = 12.0


def feather_map(fragments: Fragments, ramp_px: float = RAMP_PX, depth_jump: float = DEPTH_JUMP) -> F64:
    """(H, W) feathered visibility of a camera's view: 1 inside, ramping to 0 at boundaries.

    Boundaries are pixels at the edge of the covered region (silhouette) and pixels next to a
    depth discontinuity larger than ``depth_jump`` times the depth (the near side of an occlusion
    edge stays visible; the far side is what gets hidden, and both are ramped so weights do not
    jump there).
    """
    covered = fragments.mask
    d = np.where(covered, fragments.depth, np.inf)
    edge = np.zeros_like(covered)
    for axis in (0, 1):
        a = np.moveaxis(d, axis, 0)
        with np.errstate(invalid="ignore"):  # inf - inf between empty pixels: not a jump
            step = np.abs(a[1:] - a[:-1])
        near = np.minimum(a[1:], a[:-1])
        with np.errstate(invalid="ignore"):
            jump = ~(step <= depth_jump * near)  # also true where one side is empty (inf)
        e = np.moveaxis(edge, axis, 0)
        e[1:] |= jump
        e[:-1] |= jump
    edge &= covered
    if not edge.any():
        return covered.astype(np.float64)
    # Octagonal chamfer distance (mean of the chessboard and taxicab metrics: within 8 % of the
    # Euclidean) is ten times faster than the exact transform and plenty for a ramp.
    free = ~edge
    dist = 0.5 * (
        distance_transform_cdt(free, metric="chessboard") + distance_transform_cdt(free, metric="taxicab")
    )
    out: F64 = np.where(covered, cubic_ramp(dist / ramp_px), 0.0)
    return out


def mask_feather(mask: NDArray[np.bool_], ramp_px: float = RAMP_PX) -> F64:
    """(H, W) weight of a person mask: 0 on the background, ramping (cubic) to 1 within
    ``ramp_px`` pixels inside the outline, so colours at the outline (a mix of person and
    background) count little and the blend stays smooth there."""
    inside = np.asarray(mask, dtype=bool)
    if not inside.any():
        return np.zeros(inside.shape)
    if inside.all():
        return np.ones(inside.shape)
    dist = 0.5 * (
        distance_transform_cdt(inside, metric="chessboard") + distance_transform_cdt(inside, metric="taxicab")
    )
    return cubic_ramp(dist / ramp_px)


@dataclass(frozen=True, eq=False)
class PhotoWeights:
    """Per-point weights of one photograph.

    Attributes:
        pixels: (N, 2) projections of the points.
        visible: (N,) in front of the depth map and inside the image.
        feather: (N,) ``F_k``; certainty: (N,) ``P_k``; weight: (N,) ``F_k P_k``.
    """

    pixels: F64
    visible: NDArray[np.bool_]
    feather: F64
    certainty: F64
    weight: F64


def photo_weights(
    camera: Camera,
    fragments: Fragments,
    feather: F64,
    points: ArrayLike,
    normals: ArrayLike,
    *,
    depth_tolerance: float = DEPTH_TOLERANCE,
) -> PhotoWeights:
    """Weights ``m_k = F_k P_k`` of one photograph for (N, 3) surface points with unit normals.

    ``fragments`` and ``feather`` are the camera's z-buffer and :func:`feather_map` at the
    photograph's resolution.
    """
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    px = camera.project(p)
    depth = camera.depth(p)
    H, W = fragments.depth.shape
    ok = np.all(np.isfinite(px), axis=1)
    ij = np.zeros((len(p), 2), dtype=np.int64)
    ij[ok] = np.round(px[ok]).astype(np.int64)
    inside = ok & (ij[:, 0] >= 0) & (ij[:, 0] < W) & (ij[:, 1] >= 0) & (ij[:, 1] < H)
    zbuf = np.full(len(p), -np.inf)
    zbuf[inside] = fragments.depth[ij[inside, 1], ij[inside, 0]]
    visible = inside & (depth <= zbuf * (1.0 + depth_tolerance))
    to_cam = camera.centre - p
    to_cam /= np.maximum(np.linalg.norm(to_cam, axis=1, keepdims=True), 1e-12)
    certainty = np.clip(np.einsum("ij,ij->i", n, to_cam), 0.0, 1.0)
    f = np.zeros(len(p))
    f[visible] = feather[ij[visible, 1], ij[visible, 0]]
    certainty = np.where(visible, certainty, 0.0)
    return PhotoWeights(pixels=px, visible=visible, feather=f, certainty=certainty, weight=f * certainty)
