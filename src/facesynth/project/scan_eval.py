"""Distance from a fitted face to the LPS head scan's surface (the geometry check of issue 6)."""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import NDArray

from facesynth.fit.surface import closest_points_on_mesh, icp_similarity
from facesynth.geometry import Similarity
from facesynth.meshio import read_obj, triangulate
from facesynth.paths import LPS_HEAD_TO_CM, lps_head_dir
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["SCAN_VIEWS", "head_to_scan_mm", "narrow_face_to_scan_mm"]

# (azimuth, elevation) of the renders the build runs on: five views within 35 degrees of frontal.
SCAN_VIEWS = ((-35.0, 5.0), (-15.0, -4.0), (0.0, 6.0), (15.0, -3.0), (35.0, 4.0))
ICP_ITERATIONS = 30


@cache
def _scan() -> tuple[F64, NDArray[np.int32]]:
    mesh = read_obj(lps_head_dir() / "head.obj")
    tris, _, _ = triangulate(mesh.faces)
    return mesh.vertices * LPS_HEAD_TO_CM, tris


def _aligned_scan(vertices: F64, template: Template) -> tuple[F64, NDArray[np.int32]]:
    """The scan's vertices in the frame of ``vertices`` (ICP of the narrow face, started by
    matching the nose tip to the scan's frontmost point), and its triangles."""
    S, tris = _scan()
    face = template.region("narrow_face")
    nose = template.landmark_set("pose13").vertices[6]
    v = np.asarray(vertices, dtype=np.float64)
    start = Similarity(1.0, np.eye(3), S[np.argmax(S[:, 2])] - v[nose])
    sim = icp_similarity(v[face], S, tris, start, iterations=ICP_ITERATIONS)
    return (S - sim.t) @ sim.R / sim.scale, tris


def narrow_face_to_scan_mm(vertices: F64, template: Template) -> float:
    """Mean distance (mm) from the narrow face (ICT 0-6705) of ``vertices`` to the scan surface
    after a similarity alignment (ICP started by matching the nose tip to the scan's frontmost
    point), measured in the face's own frame, as ``benchmarks/accuracy_fit.py`` does."""
    S_t, tris = _aligned_scan(vertices, template)
    v = np.asarray(vertices, dtype=np.float64)
    return float(10.0 * closest_points_on_mesh(v[template.region("narrow_face")], S_t, tris).distances.mean())


def head_to_scan_mm(vertices: F64, template: Template) -> float:
    """Mean distance (mm) from the whole head above the chin (skull, ears, face:
    :func:`facesynth.fit.silhouette.silhouette_vertices`) to the scan surface, aligned by the
    narrow face as :func:`narrow_face_to_scan_mm` is."""
    from facesynth.fit.silhouette import silhouette_vertices

    S_t, tris = _aligned_scan(vertices, template)
    v = np.asarray(vertices, dtype=np.float64)
    return float(10.0 * closest_points_on_mesh(v[silhouette_vertices(template)], S_t, tris).distances.mean())
