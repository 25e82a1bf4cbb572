"""A textured triangle mesh: any OBJ with UVs, or the template with fitted vertices."""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.template.model import Template, vertex_normals
from facesynth.template.obj import read_obj, triangulate

__all__ = ["TexturedMesh"]

F64 = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TexturedMesh:
    """Geometry with per-corner texture coordinates.

    Attributes:
        vertices: (V, 3) float64.
        triangles: (T, 3) int64 vertex ids.
        uvs: (U, 2) float64 texture coordinates (v up), possibly empty.
        triangle_uvs: (T, 3) int64 UV id per corner, -1 where absent.
    """

    vertices: F64
    triangles: NDArray[np.int64]
    uvs: F64
    triangle_uvs: NDArray[np.int64]

    @classmethod
    def from_obj(cls, path: str | os.PathLike[str], *, scale: float = 1.0) -> TexturedMesh:
        """Read an OBJ (polygons fan-triangulated); ``scale`` converts its units (e.g. 100 for m -> cm)."""
        mesh = read_obj(Path(path))
        tris, src, corners = triangulate(mesh.faces)
        tri_uvs = np.take_along_axis(mesh.face_uvs[src], corners, axis=1)
        return cls(mesh.vertices * scale, tris.astype(np.int64), mesh.uvs, tri_uvs.astype(np.int64))

    @classmethod
    def from_template(cls, template: Template, vertices: F64 | None = None) -> TexturedMesh:
        v = template.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
        return cls(
            v, template.triangles.astype(np.int64), template.uvs, template.triangle_uvs.astype(np.int64)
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

    @cached_property
    def normals(self) -> F64:
        """(V, 3) area-weighted unit vertex normals."""
        return vertex_normals(self.vertices, self.triangles.astype(np.int32))
