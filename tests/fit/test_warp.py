import numpy as np
import pytest

from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit import closest_point_on_ray, rigidify, triangulate, warp_template
from facesynth.fit.triangulate import triangulate_marks
from facesynth.rotation import rodrigues
from facesynth.synth import make_scene


def test_zero_displacements_give_the_template(template) -> None:
    ids = template.landmark_set("dense112").vertices
    w = warp_template(template, {int(v): template.vertices[v] for v in ids})
    np.testing.assert_allclose(w.vertices, template.vertices, atol=1e-9)


def test_constrained_vertices_reach_their_targets_and_rigid_parts_stay_rigid(template) -> None:
    scene = make_scene(3, identity_sigma=1.5, expression={"jawOpen": 0.5})
    truth = scene.truth.subject_vertices
    ids = template.landmark_set("dense112").vertices
    w = warp_template(template, {int(v): truth[v] for v in ids})
    np.testing.assert_allclose(w.vertices[ids], truth[ids], atol=1e-8)
    assert w.constraint_error < 1e-8
    for name, group in template.rigid_groups.items():
        a, b = template.vertices[group], w.vertices[group]
        da = np.linalg.norm(a[:, None] - a[None, ::37], axis=-1)
        db = np.linalg.norm(b[:, None] - b[None, ::37], axis=-1)
        ratio = db[da > 0.1] / da[da > 0.1]
        assert np.ptp(ratio) < 1e-9, name  # one scale factor: distances are preserved up to scale
    free = warp_template(template, {int(v): truth[v] for v in ids}, rigid=False)
    g = template.rigid_groups["teeth_lower"]
    assert not np.allclose(free.vertices[g], w.vertices[g])


def test_rigidify_recovers_a_similarity() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(50, 3))
    R, s, t = rodrigues([0.1, 0.4, -0.2]), 1.3, np.array([1.0, 2.0, 3.0])
    moved = s * pts @ R.T + t + rng.normal(0, 1e-3, pts.shape)
    out = rigidify(pts, moved, {"g": np.arange(50)})
    np.testing.assert_allclose(out, s * pts @ R.T + t, atol=2e-3)


def test_triangulation_finds_the_point_nearest_the_rays() -> None:
    scene = make_scene(1, sigma_px=0.0)
    cams = list(scene.truth.cameras.values())
    p = np.array([0.5, 1.0, 9.0])
    t = triangulate(cams, np.array([c.project(p[None])[0] for c in cams]))
    np.testing.assert_allclose(t.point, p, atol=1e-9)
    assert t.views == 5
    assert t.rms_px < 1e-9
    assert t.ray_angle_deg > 60


def test_parallel_rays_and_single_views() -> None:
    scene = make_scene(1, sigma_px=0.0)
    cam = scene.truth.cameras["view0"]
    p = np.array([0.5, 1.0, 9.0])
    xy = cam.project(p[None])[0]
    with pytest.raises(DegenerateDataError, match="parallel"):
        triangulate([cam, cam], np.array([xy, xy]), name="refine point 42")
    with pytest.raises(InputError, match="one view"):
        triangulate([cam], xy[None])
    on_ray = closest_point_on_ray(cam, xy, p + np.array([0.3, -0.2, 0.1]))
    np.testing.assert_allclose(cam.project(on_ray[None])[0], xy, atol=1e-9)
    near = triangulate([cam], xy[None], near=p)
    np.testing.assert_allclose(near.point, p, atol=1e-9)
    with pytest.raises(InputError, match="no camera for image"):
        triangulate_marks(scene.truth.cameras, {"nowhere": xy, "view0": xy}, name="p")


def test_warp_bad_input(template) -> None:
    with pytest.raises(InputError, match="no 3D points"):
        warp_template(template, {})
    with pytest.raises(InputError, match="vertex ids"):
        warp_template(template, {10**7: np.zeros(3)})
    with pytest.raises(InputError, match="base_vertices"):
        warp_template(template, {0: np.zeros(3)}, base_vertices=np.zeros((3, 3)))
