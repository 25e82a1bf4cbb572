"""The real-time view's lighter level of detail: fewer triangles over the same vertices."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.render import TexturedMesh
from facesynth.render.lod import coarser_triangles
from facesynth.studio.scene import LOD2_KEEP, LOD_KEEP
from facesynth.template import Template

# The coarse face must cover the same surface: its area within this fraction of the full one.
AREA_TOLERANCE = 0.05


def _area(v: np.ndarray, t: np.ndarray) -> float:
    return float(
        0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1).sum()
    )


def _normals(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    return n.sum(axis=0) / np.linalg.norm(n.sum(axis=0))


@pytest.mark.parametrize("keep", [LOD_KEEP, LOD2_KEEP])  # the studio's levels
def test_coarse_face_keeps_vertices_surface_and_seams(template: Template, keep: float) -> None:
    split = TexturedMesh.from_template(template).split_corners()
    pts = template.vertices[split.vertex]
    name, tris = split.groups[0]
    assert name == "M_Face"
    full = split.triangles[tris]
    coarse = coarser_triangles(pts, full, keep)
    assert len(coarse) == pytest.approx(keep * len(full), rel=0.1)
    assert set(np.unique(coarse)) <= set(np.unique(full))  # original vertices only
    assert np.all(
        (coarse[:, 0] != coarse[:, 1]) & (coarse[:, 1] != coarse[:, 2]) & (coarse[:, 0] != coarse[:, 2])
    )
    assert len(np.unique(np.sort(coarse, axis=1), axis=0)) == len(coarse)
    assert _area(pts, coarse) == pytest.approx(_area(pts, full), rel=AREA_TOLERANCE)
    assert float(_normals(pts, coarse) @ _normals(pts, full)) > 0.99  # same orientation

    # Borders (UV seams, the face's outline) are kept, so no crack opens between islands.
    def border(t: np.ndarray) -> set[tuple[int, int]]:
        e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        u, c = np.unique(e, axis=0, return_counts=True)
        return {tuple(x) for x in u[c == 1]}

    full_border_vertices = {v for e in border(full) for v in e}
    coarse_border_vertices = {v for e in border(coarse) for v in e}
    assert full_border_vertices <= coarse_border_vertices  # every border vertex survives


def test_keep_is_checked() -> None:
    with pytest.raises(InputError, match="keep"):
        coarser_triangles(np.zeros((3, 3)), [[0, 1, 2]], 0.0)
    with pytest.raises(InputError, match="triangles"):
        coarser_triangles(np.zeros((3, 3)), [0, 1, 2], 0.5)
