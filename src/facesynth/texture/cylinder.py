"""The paper's cylindrical texture map (§3.2).

Texture coordinates are cylindrical about the head's vertical axis: ``u = (theta + pi) / 2 pi``
with ``theta = atan2(x - x_c, z - z_c)`` (so u = 0.5 is the front, +z), ``v`` the height from the
bottom to the top of the mesh. Each texel casts a ray from the cylinder toward the axis; the first
intersection with the mesh is the texel's surface point.

**Multiple intersections.** Where a ray meets the mesh more than once — the ears, and the head
behind them — only the first (outermost) hit gets texels: the skin behind an ear is not in a
cylindrical map at all, so a renderer using these texture coordinates paints it with whatever
the ear covers there. The paper treats the ears separately (§3.4); the UV atlas has no such
problem, which is why it is the default kind.

The outermost hit per texel is found by z-buffering the mesh in (theta, height) with the radius
as the "inverse depth" (largest radius wins), and the point is then the exact intersection of the
texel's ray with that triangle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import TexturedMesh
from facesynth.render._raster_kernel import rasterize_new
from facesynth.texture import _kernel
from facesynth.texture.atlas import AtlasTexture, blend_points, finish_texture, prepare_views
from facesynth.texture.weights import RAMP_PX
from facesynth.typing import F64

__all__ = ["CylinderMap", "cylindrical_uvs", "extract_cylindrical"]


@dataclass(frozen=True)
class CylinderMap:
    """The cylinder: axis through (x_c, z_c), parallel to +y, heights [y_min, y_max]."""

    x_c: float
    z_c: float
    y_min: float
    y_max: float

    @classmethod
    def around(cls, vertices: F64) -> CylinderMap:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        return cls(float((lo[0] + hi[0]) / 2), float((lo[2] + hi[2]) / 2), float(lo[1]), float(hi[1]))

    def uv(self, points: F64) -> F64:
        """(N, 2) cylindrical texture coordinates of (N, 3) points."""
        theta = np.arctan2(points[:, 0] - self.x_c, points[:, 2] - self.z_c)
        out: F64 = np.stack(
            [(theta + np.pi) / (2 * np.pi), (points[:, 1] - self.y_min) / (self.y_max - self.y_min)], axis=1
        )
        return out


def cylindrical_uvs(mesh: TexturedMesh, cylinder: CylinderMap | None = None) -> TexturedMesh:
    """The mesh with cylindrical per-corner UVs; triangles across the back seam get u beyond 1 on
    the wrapped corners (so they stay contiguous)."""
    cyl = cylinder or CylinderMap.around(mesh.vertices)
    uv = cyl.uv(mesh.vertices)
    corners = uv[mesh.triangles]  # (T, 3, 2)
    u = corners[:, :, 0]
    wraps = (u.max(axis=1) - u.min(axis=1)) > 0.5
    u[wraps] = np.where(u[wraps] < 0.5, u[wraps] + 1.0, u[wraps])
    flat = corners.reshape(-1, 2)
    return TexturedMesh(mesh.vertices, mesh.triangles, flat, np.arange(len(flat)).reshape(-1, 3))


def _surface(mesh: TexturedMesh, cyl: CylinderMap, size: int) -> tuple[NDArray[np.int64], F64, F64]:
    """Texel indices with a hit, their outermost surface points and normals."""
    v = mesh.vertices
    theta = np.arctan2(v[:, 0] - cyl.x_c, v[:, 2] - cyl.z_c)
    radius = np.hypot(v[:, 0] - cyl.x_c, v[:, 2] - cyl.z_c)
    col = (theta + np.pi) / (2 * np.pi) * (size - 1)
    row = (cyl.y_max - v[:, 1]) / (cyl.y_max - cyl.y_min) * (size - 1)
    tri = mesh.triangles
    c = col[tri]
    wraps = (c.max(axis=1) - c.min(axis=1)) > 0.5 * size
    # Triangles across the seam are drawn twice, shifted by a full turn either way.
    extra_idx = np.nonzero(wraps)[0]
    xy = np.stack([col, row], axis=1)
    n = len(v)
    turn = np.array([size - 1.0, 0.0])
    xy_all = np.concatenate([xy, xy + turn, xy - turn])
    w_all = np.concatenate([radius, radius, radius])
    base = tri[~wraps]
    lo = np.where(c[wraps] < 0.5 * size, tri[wraps] + n, tri[wraps])  # shift low-theta corners up
    hi = np.where(c[wraps] >= 0.5 * size, tri[wraps] + 2 * n, tri[wraps])  # or high ones down
    tris = np.concatenate([base, lo, hi])
    source = np.concatenate([np.nonzero(~wraps)[0], extra_idx, extra_idx])
    bands = 2 * numba.get_num_threads()
    _, tri_id, _ = rasterize_new(
        np.ascontiguousarray(xy_all), w_all, np.ascontiguousarray(tris), size, size, 0, bands
    )
    hit = np.flatnonzero(tri_id.reshape(-1) >= 0)
    t = source[tri_id.reshape(-1)[hit]]
    rows, cols = np.divmod(hit, size)
    th = cols / (size - 1) * 2 * np.pi - np.pi
    y = cyl.y_max - rows / (size - 1) * (cyl.y_max - cyl.y_min)
    direction = -np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], axis=1)  # toward the axis
    far = 10.0 * float(np.max(radius)) + 1.0
    origin = np.stack([cyl.x_c - far * direction[:, 0], y, cyl.z_c - far * direction[:, 2]], axis=1)
    a, b, cc = (v[tri[t, k]] for k in range(3))
    e1, e2 = b - a, cc - a
    pvec = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", pvec, e1)
    safe = np.where(np.abs(det) > 1e-12, det, 1e-12)
    tvec = origin - a
    bu = np.einsum("ij,ij->i", pvec, tvec) / safe
    q = np.cross(tvec, e1)
    bv = np.einsum("ij,ij->i", q, direction) / safe
    # The hit triangle came from a piecewise-linear (theta, y) raster; clamp to stay on it.
    bu, bv = np.clip(bu, 0, 1), np.clip(bv, 0, 1)
    s = np.maximum(bu + bv, 1.0)
    bu, bv = bu / s, bv / s
    bary = np.stack([1 - bu - bv, bu, bv], axis=1).astype(np.float32)
    points, normals = _kernel.surface_points(t.astype(np.int32), bary, v, tri, mesh.normals)
    return hit, points, normals


def extract_cylindrical(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    size: int = 1024,
    colour_consistency: bool = True,
    ramp_px: float = RAMP_PX,
    cylinder: CylinderMap | None = None,
) -> tuple[AtlasTexture, TexturedMesh]:
    """The paper's cylindrical texture (§3.2) and the mesh with matching cylindrical UVs."""
    if not photos:
        raise InputError("photos: need at least one photograph")
    cyl = cylinder or CylinderMap.around(mesh.vertices)
    hit, points, normals = _surface(mesh, cyl, size)
    views = prepare_views(mesh, photos, ramp_px)
    acc_w, acc_c, corrections = blend_points(points, normals, views, colour_consistency=colour_consistency)
    texture, seen, weight = finish_texture(hit, acc_w, acc_c, size)
    inside = np.zeros(size * size, dtype=bool)
    inside[hit] = True
    atlas = AtlasTexture(
        texture=texture, seen=seen, inside=inside.reshape(size, size), weight=weight, corrections=corrections
    )
    return atlas, cylindrical_uvs(mesh, cyl)
