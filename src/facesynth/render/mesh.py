"""A textured triangle mesh: any OBJ with UVs, or the template with fitted vertices."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.meshio import read_obj, triangulate
from facesynth.template.model import Template, vertex_normals
from facesynth.typing import F64

__all__ = ["CornerSplit", "TexturedMesh"]

# ICT-FaceKit's overlay shells and cards, left out of what is textured, rendered and exported
# (see TexturedMesh.from_template).
OVERLAY_MATERIALS = ("M_EyeOcclusion", "M_LacrimalFluid", "M_EyeBlend", "M_EyeLashes")


@dataclass(frozen=True, eq=False)
class CornerSplit:
    """A textured mesh with one vertex per distinct (vertex, UV) corner pair, as GPUs need.

    Attributes:
        vertex: (R,) int64 the mesh vertex each split vertex copies.
        triangles: (T, 3) int64 split-vertex ids.
        uv: (R, 2) float64 texture coordinates (v up) moved into the [0, 1] tile of the
            vertex's material (each material has its own texture).
        groups: (material name, triangle ids) as :meth:`TexturedMesh.texture_groups`.
    """

    vertex: NDArray[np.int64]
    triangles: NDArray[np.int64]
    uv: F64
    groups: list[tuple[str, NDArray[np.int64]]]


@dataclass(frozen=True, eq=False)
class TexturedMesh:
    """Geometry with per-corner texture coordinates.

    Attributes:
        vertices: (V, 3) float64.
        triangles: (T, 3) int64 vertex ids.
        uvs: (U, 2) float64 texture coordinates (v up), possibly empty.
        triangle_uvs: (T, 3) int64 UV id per corner, -1 where absent.
        triangle_material: (T,) int64 index into ``materials`` (None: one material).
        materials: material names; a mesh with several has one texture per material (ICT's eyes
            share the face's UV square, its other parts sit in their own UDIM tiles).
    """

    vertices: F64
    triangles: NDArray[np.int64]
    uvs: F64
    triangle_uvs: NDArray[np.int64]
    triangle_material: NDArray[np.int64] | None = None
    materials: tuple[str, ...] = ()

    def texture_groups(self) -> list[tuple[str, NDArray[np.int64], float]]:
        """(material name, its triangles, u offset of its UDIM tile), largest first; one group
        named ``""`` holding every triangle when the mesh has a single material."""
        if self.triangle_material is None or len(set(self.triangle_material.tolist())) <= 1:
            return [("", np.arange(len(self.triangles), dtype=np.int64), 0.0)]
        groups = []
        for m in np.unique(self.triangle_material):
            tris = np.nonzero(self.triangle_material == m)[0].astype(np.int64)
            u = self.uvs[self.triangle_uvs[tris], 0] if self.has_uvs else np.zeros(1)
            name = self.materials[m] if 0 <= m < len(self.materials) else f"material{m}"
            groups.append((name, tris, float(np.floor(u.min() + 1e-6))))
        groups.sort(key=lambda g: -len(g[1]))
        return groups

    @classmethod
    def from_obj(
        cls,
        path: str | os.PathLike[str],
        *,
        scale: float = 1.0,
        drop_materials: Sequence[str] = OVERLAY_MATERIALS,
    ) -> TexturedMesh:
        """Read an OBJ (polygons fan-triangulated); ``scale`` converts its units (e.g. 100 for m -> cm).

        Triangles of the ``drop_materials`` (ICT's transparent overlays, when the OBJ is a mesh in
        the template's topology) are left out, as in :meth:`from_template`.
        """
        mesh = read_obj(Path(path))
        tris, src, corners = triangulate(mesh.faces)
        tri_uvs = np.take_along_axis(mesh.face_uvs[src], corners, axis=1)
        material = np.maximum(mesh.face_material[src], 0).astype(np.int64)
        names = mesh.materials or ("default",)
        dropped = [names.index(m) for m in drop_materials if m in names]
        keep = ~np.isin(material, dropped)
        return cls(
            mesh.vertices * scale,
            tris[keep].astype(np.int64),
            mesh.uvs,
            tri_uvs[keep].astype(np.int64),
            material[keep],
            names,
        )

    @classmethod
    def from_template(
        cls,
        template: Template,
        vertices: F64 | None = None,
        *,
        drop_materials: Sequence[str] = OVERLAY_MATERIALS,
    ) -> TexturedMesh:
        """The template (or a fitted mesh in its topology) as a textured mesh.

        ICT's eye-occlusion, lacrimal-fluid and eye-blend shells are transparent overlays for
        real-time shading, not surfaces: drawn opaque they would hide the eyes, so they are left
        out by default. So are the lashes: cards made for an alpha-mapped lash texture the kit
        does not ship; drawn opaque with the photographs' colours they showed as dark crescents
        over the lids, reaching past the eyes' corners (UTwente ``subject1``, held out right
        view: 29.33 dB with them, 29.49 without), while the photographs' own lashes are in the
        lids' texture anyway.
        """
        v = template.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
        material = template.face_material[template.triangle_face].astype(np.int64)
        dropped = [template.materials.index(m) for m in drop_materials if m in template.materials]
        keep = ~np.isin(material, dropped)
        return cls(
            v,
            template.triangles[keep].astype(np.int64),
            template.uvs,
            template.triangle_uvs[keep].astype(np.int64),
            material[keep],
            template.materials,
        )

    @property
    def has_uvs(self) -> bool:
        return len(self.uvs) > 0 and bool(np.all(self.triangle_uvs >= 0))

    def corner_uvs(self) -> F64:
        """(T, 3, 2) UV of each triangle corner; raises if the mesh has none."""
        if not self.has_uvs:
            raise InputError("mesh: has no texture coordinates (every triangle corner needs a UV)")
        out: F64 = self.uvs[self.triangle_uvs]
        return out

    def split_corners(self) -> CornerSplit:
        """The mesh split at UV seams (first-occurrence order, deterministic); see
        :class:`CornerSplit`. Raises if the mesh has no UVs."""
        self.corner_uvs()  # raises for a mesh without UVs
        corner_v = self.triangles.reshape(-1)
        corner_uv = self.triangle_uvs.reshape(-1)
        pairs = corner_v.astype(np.int64) * (len(self.uvs) + 1) + corner_uv
        _, first, inverse = np.unique(pairs, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        split_tris = rank[inverse].reshape(-1, 3).astype(np.int64)
        uv = self.uvs[corner_uv[first[order]]].copy()
        groups = self.texture_groups()
        u_shift = np.zeros(len(uv))
        for _, tris, u_offset in groups:
            u_shift[split_tris[tris].ravel()] = u_offset
        uv[:, 0] -= u_shift
        return CornerSplit(
            corner_v[first[order]].astype(np.int64), split_tris, uv, [(n, t) for n, t, _ in groups]
        )

    @cached_property
    def normals(self) -> F64:
        """(V, 3) area-weighted unit vertex normals."""
        return vertex_normals(self.vertices, self.triangles.astype(np.int32))
