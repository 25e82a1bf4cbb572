"""The generic head template: geometry, UVs, parts and named landmark sets."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.typing import F64, I32

__all__ = ["LandmarkSet", "Template", "vertex_normals"]


@dataclass(frozen=True)
class LandmarkSet:
    """A named, ordered set of template vertices.

    Attributes:
        name: the set's name (``"pose13"``, ``"ibug68"``, ...).
        labels: one label per vertex.
        vertices: (N,) int64 template vertex ids.
    """

    name: str
    labels: tuple[str, ...]
    vertices: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True, eq=False)
class Template:
    """A generic head mesh (§2: the generic face model) with its semantics.

    Attributes:
        vertices: (V, 3) float64 positions (template frame: cm, +y up, face toward +z).
        faces: (F, 4) int32 polygons as in the source file, padded with -1 (quads kept for export).
        face_uvs: (F, 4) int32 UV id per polygon corner, -1 where absent.
        uvs: (U, 2) float64 texture coordinates, v up.
        triangles: (T, 3) int32 fan triangulation of ``faces``.
        triangle_uvs: (T, 3) int32 UV id per triangle corner.
        triangle_face: (T,) int32 source polygon of each triangle.
        face_material: (F,) int32 index into ``materials``.
        materials: material names.
        parts: part name -> (start, stop) vertex range.
        regions: region name -> (start, stop) vertex range: every part and the named areas
            within them (``narrow_face``, where the dense landmarks are drawn and the shape
            error is measured); see :meth:`region`.
        landmarks68: (68,) int64 vertex ids in iBUG-68 order.
        landmark_sets: set name -> LandmarkSet.
        rigid_groups: group name -> (N,) int64 vertex ids of a part that moves rigidly
            (``eye_left``, ``eye_right``, ``teeth_upper``, ``teeth_lower``).
        polylines: feature name -> (N,) int64 ordered vertex chain (eyebrows, eyelids, lips,
            jawline, nose, hairline, ears; see :mod:`facesynth.template.polylines`).
        source: the file the geometry came from.
    """

    vertices: F64
    faces: I32
    face_uvs: I32
    uvs: F64
    triangles: I32
    triangle_uvs: I32
    triangle_face: I32
    face_material: I32
    materials: tuple[str, ...]
    parts: Mapping[str, tuple[int, int]]
    landmarks68: NDArray[np.int64]
    landmark_sets: Mapping[str, LandmarkSet] = field(default_factory=dict)
    rigid_groups: Mapping[str, NDArray[np.int64]] = field(default_factory=dict)
    polylines: Mapping[str, NDArray[np.int64]] = field(default_factory=dict)
    regions: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    source: Path | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    def landmark_set(self, name: str) -> LandmarkSet:
        """The landmark set ``name``; raises :class:`InputError` listing the known ones."""
        try:
            return self.landmark_sets[name]
        except KeyError:
            raise InputError(
                f"landmark set {name!r} is unknown; the template has {sorted(self.landmark_sets)}"
            ) from None

    def polyline(self, name: str) -> NDArray[np.int64]:
        """The feature polyline ``name``; raises :class:`InputError` listing the known ones."""
        try:
            return self.polylines[name]
        except KeyError:
            raise InputError(
                f"polyline {name!r} does not exist; the template has {sorted(self.polylines)}"
            ) from None

    def part_vertices(self, name: str) -> NDArray[np.int64]:
        """(N,) int64 vertex ids of part ``name``."""
        try:
            start, stop = self.parts[name]
        except KeyError:
            raise InputError(f"part {name!r} is unknown; the template has {sorted(self.parts)}") from None
        return np.arange(start, stop, dtype=np.int64)

    def region(self, name: str) -> NDArray[np.int64]:
        """(N,) int64 vertex ids of region ``name`` (a part, or ``narrow_face``)."""
        try:
            start, stop = self.regions[name]
        except KeyError:
            raise InputError(f"region {name!r} is unknown; the template has {sorted(self.regions)}") from None
        return np.arange(start, stop, dtype=np.int64)

    @cached_property
    def normals(self) -> F64:
        """(V, 3) unit vertex normals of the template itself (computed once)."""
        n = self.vertex_normals()
        n.setflags(write=False)
        return n

    def vertex_normals(self, vertices: F64 | None = None) -> F64:
        """(V, 3) unit area-weighted vertex normals of this topology with ``vertices``."""
        return vertex_normals(self.vertices if vertices is None else vertices, self.triangles)


def vertex_normals(vertices: F64, triangles: I32) -> F64:
    """(V, 3) unit vertex normals: the area-weighted sum of incident triangle normals.

    Vertices in no triangle get a zero normal.
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[triangles]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 * area
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, triangles[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    unit: F64 = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return unit
