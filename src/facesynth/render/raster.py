"""Rasterizing a mesh for a camera: depth, triangle id and perspective-correct barycentrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth._numba import numba
from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.render import _raster_kernel
from facesynth.typing import F64

__all__ = ["Fragments", "rasterize", "rasterize_uv"]


@dataclass(frozen=True, eq=False)
class Fragments:
    """What the z-buffer saw, per pixel.

    Attributes:
        depth: (H, W) float64 camera-frame depth of the nearest surface, +inf where empty.
        triangle: (H, W) int32 index of that triangle, -1 where empty.
        bary: (H, W, 3) float32 perspective-correct barycentric coordinates in it.
    """

    depth: F64
    triangle: NDArray[np.int32]
    bary: NDArray[np.float32]

    @property
    def mask(self) -> NDArray[np.bool_]:
        """(H, W) where the mesh covers the pixel."""
        return self.triangle >= 0

    def interpolate(self, attribute: ArrayLike, triangles: ArrayLike) -> F64:
        """(H, W, C) per-pixel interpolation of a per-vertex (V, C) or per-corner (T, 3, C)
        attribute; zeros where empty."""
        from facesynth.render._sample_kernel import interpolate

        a = np.asarray(attribute, dtype=np.float64)
        corners = a[np.asarray(triangles)] if a.ndim == 2 else a  # (T, 3, C)
        return interpolate(self.triangle, self.bary, np.ascontiguousarray(corners))


def _check_mesh(vertices: ArrayLike, triangles: ArrayLike) -> tuple[F64, NDArray[np.int64]]:
    v = as_array(vertices, "vertices", ("V", 3), contiguous=True)
    t = as_array(triangles, "triangles", ("T", 3), dtype=np.int64, contiguous=True)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise InputError("triangles: a vertex index is out of range")
    if not np.all(np.isfinite(v)):
        raise InputError("vertices: must be finite")
    return v, t


def _run(xy: F64, w: F64, tri: NDArray[np.int64], width: int, height: int, cull: int) -> Fragments:
    depth, tri_id, bary = _raster_kernel.rasterize_new(
        np.ascontiguousarray(xy),
        np.ascontiguousarray(w),
        tri,
        width,
        height,
        int(cull),
        2 * numba.get_num_threads(),
    )
    return Fragments(depth=depth, triangle=tri_id, bary=bary)


def rasterize(
    camera: Camera,
    vertices: ArrayLike,
    triangles: ArrayLike,
    *,
    cull_backfaces: bool = False,
    scale: int = 1,
) -> Fragments:
    """Z-buffer the mesh as ``camera`` sees it, at ``scale`` times its resolution.

    Triangles with a vertex at or behind the camera are dropped (no near-plane clipping: faces
    are photographed from tens of centimetres). With ``cull_backfaces`` triangles wound
    clockwise on screen (back faces of a mesh with outward, counter-clockwise triangles, such as
    ICT's) are skipped. ``scale > 1`` supersamples (pixel centres of the finer grid).
    """
    v, t = _check_mesh(vertices, triangles)
    if scale < 1:
        raise InputError(f"scale: expected a positive integer, got {scale}")
    xc = camera.to_camera_frame(v)
    z = xc[:, 2]
    w = np.where(z > 0, 1.0 / np.where(z > 0, z, 1.0), -1.0)
    f = camera.f * scale
    # A pixel centre (i, j) of the fine grid sits at ((i + 0.5) / scale - 0.5) coarse pixels.
    cx = (camera.cx + 0.5) * scale - 0.5
    cy = (camera.cy + 0.5) * scale - 0.5
    xy = np.stack([f * xc[:, 0] * w + cx, f * xc[:, 1] * w + cy], axis=1)
    xy[z <= 0] = 0.0
    # A face wound counter-clockwise about its outward normal, seen from outside, has negative
    # signed area in (x right, y down) pixel coordinates: back faces have positive area.
    return _run(xy, w, t, camera.width * scale, camera.height * scale, -1 if cull_backfaces else 0)


def rasterize_uv(uvs: ArrayLike, uv_triangles: ArrayLike, size: tuple[int, int]) -> Fragments:
    """Rasterize UV triangles into a (height, width) texture grid (v up: row = (1 - v)(H - 1)).

    Returns fragments whose ``triangle`` says which triangle covers each texel centre and whose
    ``bary`` are (affine) barycentrics; ``depth`` is 1 where covered.
    """
    uv = np.asarray(uvs, dtype=np.float64)
    t = np.ascontiguousarray(uv_triangles, dtype=np.int64)
    width, height = size
    xy = np.stack([uv[:, 0] * (width - 1), (1.0 - uv[:, 1]) * (height - 1)], axis=1)
    return _run(xy, np.ones(len(uv)), t, width, height, 0)
