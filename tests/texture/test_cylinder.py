import numpy as np
import pytest

from facesynth.render import TexturedMesh
from facesynth.texture.cylinder import CylinderMap, _surface, cylindrical_uvs


def ray_hits(mesh: TexturedMesh, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """All distances along a ray at which it meets the mesh (brute force)."""
    v, t = mesh.vertices, mesh.triangles
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", p, e1)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
    s = origin - a
    u = np.einsum("ij,ij->i", p, s) * inv
    q = np.cross(s, e1)
    w = (q @ direction) * inv
    dist = np.einsum("ij,ij->i", q, e2) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (dist > 0)
    return np.sort(dist[hit])


def test_texels_take_the_outermost_hit_so_the_head_behind_the_ears_is_not_mapped(template) -> None:
    face = template.triangles[template.triangles.max(axis=1) < template.regions["face"][1]]
    mesh = TexturedMesh(
        template.vertices, face.astype(np.int64), template.uvs, template.triangle_uvs[: len(face)]
    )
    cyl = CylinderMap.around(template.vertices[template.region("face")])
    size = 256
    _, points, _ = _surface(mesh, cyl, size)
    on_ear = np.nonzero(np.abs(points[:, 0]) > 8.3)[0]
    assert len(on_ear) > 20
    checked = 0
    for k in on_ear[:: max(1, len(on_ear) // 15)]:
        p = points[k]
        radial = np.array([p[0] - cyl.x_c, 0.0, p[2] - cyl.z_c])
        direction = -radial / np.linalg.norm(radial)
        origin = p - 50.0 * direction
        hits = ray_hits(mesh, origin, direction)
        if len(hits) >= 2:
            checked += 1
            # The texel's point is the first hit; the skin behind the ear is hit later, unmapped.
            assert hits[0] == pytest.approx(50.0, abs=0.05)
    assert checked >= 3


def test_cylindrical_uvs_keep_seam_triangles_contiguous(template) -> None:
    mesh = TexturedMesh.from_template(template)
    cyl_mesh = cylindrical_uvs(mesh)
    uv = cyl_mesh.corner_uvs()
    cyl = CylinderMap.around(template.vertices)
    radius = np.hypot(template.vertices[:, 0] - cyl.x_c, template.vertices[:, 2] - cyl.z_c)
    away_from_axis = radius[mesh.triangles].min(axis=1) > 1.0  # theta is undefined on the axis
    assert np.all(np.ptp(uv[away_from_axis, :, 0], axis=1) < 0.5)
    front = template.landmark_set("pose13").vertices[6]  # nose tip
    k = np.nonzero(mesh.triangles[:, 0] == front)[0][0]
    assert uv[k, 0, 0] == pytest.approx(0.5, abs=0.02)  # the front is the middle of the map
