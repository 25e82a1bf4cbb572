import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.render import rasterize, rasterize_uv
from tests.render.helpers import box_scene, front_camera, ray_cast


def test_z_buffer_matches_a_brute_force_ray_cast() -> None:
    v, t = box_scene()
    cam = front_camera()
    frag = rasterize(cam, v, t)
    ids, depth = ray_cast(cam, v, t)
    agree = frag.triangle == ids
    # Pixel centres exactly on a shared edge may go either way; nothing else may differ.
    assert agree.mean() > 0.99
    both = agree & (ids >= 0)
    np.testing.assert_allclose(frag.depth[both], depth[both], rtol=1e-9)
    assert np.all(np.isinf(frag.depth[ids < 0] if (ids < 0).any() else []))
    # Perspective-correct barycentrics put the interpolated point on the pixel's ray.
    points = frag.interpolate(v, t)
    ys, xs = np.nonzero(both)
    reproj = cam.project(points[ys, xs])
    np.testing.assert_allclose(reproj, np.stack([xs, ys], axis=1), atol=1e-4)


def test_back_face_culling_changes_nothing_on_a_closed_convex_mesh(template) -> None:
    # The eyeball shells are closed and convex enough: culling must not change what is seen.
    group = template.rigid_groups["eye_left"]
    inside = np.isin(template.triangles, group).all(axis=1)
    tri = template.triangles[inside]
    R = np.diag([1.0, -1.0, -1.0])
    cam = front_camera(120, 120, distance=30.0, f=2500.0).replace(t=-R @ np.array([3.2, 3.6, 38.0]))
    full = rasterize(cam, template.vertices, tri)
    culled = rasterize(cam, template.vertices, tri, cull_backfaces=True)
    assert full.mask.sum() > 1000
    assert (full.triangle == culled.triangle).mean() > 0.995


def test_culling_drops_triangles_wound_away_from_the_camera() -> None:
    v, t = box_scene()
    cam = front_camera()
    front = t[:1]  # counter-clockwise about +z, its normal faces the camera at +z
    assert np.cross(v[1] - v[0], v[2] - v[0])[2] > 0
    assert rasterize(cam, v, front, cull_backfaces=True).mask.sum() > 0
    assert rasterize(cam, v, front[:, ::-1], cull_backfaces=True).mask.sum() == 0
    assert rasterize(cam, v, front[:, ::-1]).mask.sum() > 0


def test_supersampling_covers_the_same_area() -> None:
    v, t = box_scene()
    cam = front_camera()
    coarse = rasterize(cam, v, t).mask.mean()
    fine = rasterize(cam, v, t, scale=3).mask.mean()
    assert fine == pytest.approx(coarse, abs=0.01)


def test_uv_rasterization_covers_uv_triangles() -> None:
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    frag = rasterize_uv(uv, np.array([[0, 1, 2]]), (64, 64))
    assert frag.mask.mean() == pytest.approx(0.5, abs=0.03)
    assert frag.mask[-3, 2]  # v up: (0, 0) is the bottom-left texel
    assert not frag.mask[2, -3]


def test_bad_meshes() -> None:
    cam = front_camera()
    with pytest.raises(InputError, match="out of range"):
        rasterize(cam, np.zeros((3, 3)), np.array([[0, 1, 5]]))
    with pytest.raises(InputError, match=r"\(V, 3\)"):
        rasterize(cam, np.zeros((3, 2)), np.array([[0, 1, 2]]))
