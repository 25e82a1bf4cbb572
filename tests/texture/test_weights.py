import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.render import TexturedMesh, rasterize
from facesynth.texture import Photo, cubic_ramp, extract_atlas, feather_map, photo_weights
from tests.render.helpers import box_scene, front_camera


def test_cubic_ramp_shape() -> None:
    t = np.linspace(-0.5, 1.5, 201)
    r = cubic_ramp(t)
    assert r[0] == 0.0
    assert r[-1] == 1.0
    assert cubic_ramp(0.5) == pytest.approx(0.5)
    assert np.all(np.diff(r) >= 0)
    h = 1e-6
    assert (cubic_ramp(h) - cubic_ramp(0.0)) / h == pytest.approx(0.0, abs=1e-5)  # flat at both ends
    assert (cubic_ramp(1.0) - cubic_ramp(1.0 - h)) / h == pytest.approx(0.0, abs=1e-5)


def test_feathering_ramps_from_silhouette_and_occlusion_edges() -> None:
    v, t = box_scene()
    cam = front_camera(160, 120, f=300.0)
    frag = rasterize(cam, v, t[:4])  # the two quads: the near one hides part of the far one
    F = feather_map(frag, ramp_px=8.0)
    near_quad = (frag.triangle >= 0) & (frag.triangle <= 1)
    far = (frag.triangle >= 2) & frag.mask
    assert F[~frag.mask].max() == 0.0
    assert F[near_quad].max() == pytest.approx(1.0)
    # Along a row through the middle, the near quad ramps up from its edge over 8 pixels.
    row = int(cam.project(np.array([[0.0, 0.0, 0.0]]))[0, 1])
    xs = np.nonzero(near_quad[row])[0]
    profile = F[row, xs[0] : xs[0] + 10]
    assert profile[0] == 0.0
    assert np.all(np.diff(profile) >= -1e-12)
    assert profile[9] == pytest.approx(1.0)
    # The far quad is ramped down next to the occluding near quad, not just at its own border.
    beside = far & (np.abs(np.arange(160)[None, :] - xs[0]) <= 2) & (np.arange(120)[:, None] == row)
    assert F[beside].max() < 0.2


def test_weights_vanish_where_occluded_and_follow_the_normal() -> None:
    v, t = box_scene()
    cam = front_camera(160, 120, f=300.0)
    frag = rasterize(cam, v, t[:4])
    F = feather_map(frag, 8.0)
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -5.0], [2.5, 0.0, -5.0], [0.0, 0.0, 0.0]])
    normals = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]])
    w = photo_weights(cam, frag, F, pts, normals)
    assert list(w.visible) == [True, False, True, True]
    assert w.weight[1] == 0.0  # hidden behind the near quad
    assert w.weight[3] == 0.0  # back-facing: no positional certainty
    to_cam = cam.centre - pts[2]
    assert w.certainty[2] == pytest.approx(to_cam[2] / np.linalg.norm(to_cam))


def square_mesh() -> TexturedMesh:
    v = np.array([[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [-2.0, 2.0, 0.0]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    return TexturedMesh(v, tri, uv, tri.copy())


def test_a_texel_seen_by_one_camera_is_that_cameras_pixel() -> None:
    mesh = square_mesh()
    cam = front_camera(64, 64, distance=10.0, f=100.0)
    rng = np.random.default_rng(0)
    image = rng.uniform(0, 1, (64, 64, 3)).astype(np.float32)
    atlas = extract_atlas(mesh, [Photo("only", cam, image)], size=64, colour_consistency=False)
    # Texel (row, col) <-> uv <-> 3D point on the square <-> pixel.
    rows, cols = np.nonzero(atlas.seen & (atlas.weight > 0.5))
    u, v = cols / 63.0, 1.0 - rows / 63.0
    pts = np.stack([-2 + 4 * u, -2 + 4 * v, np.zeros_like(u)], axis=1)
    px = cam.project(pts)
    expect = np.clip(_catmull_rom_sample(image, px[:, 0], px[:, 1]), 0, 1)
    np.testing.assert_allclose(atlas.texture[rows, cols], expect, atol=1e-5)
    assert len(rows) > 500


def _keys(d: np.ndarray) -> np.ndarray:
    """Keys' (1981) cubic convolution kernel, a = -1/2, at distances ``d``."""
    d = np.abs(d)
    near = 1.5 * d**3 - 2.5 * d**2 + 1
    far = -0.5 * d**3 + 2.5 * d**2 - 4 * d + 2
    return np.where(d < 1, near, np.where(d < 2, far, 0.0))


def _catmull_rom_sample(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cubic convolution of ``image`` at pixel coordinates (x, y), border pixels repeated."""
    H, W = image.shape[:2]
    out = np.zeros((len(x), image.shape[2]))
    for j in range(-1, 3):
        for i in range(-1, 3):
            xi, yj = np.floor(x).astype(int) + i, np.floor(y).astype(int) + j
            weight = _keys(x - xi) * _keys(y - yj)
            out += weight[:, None] * image[np.clip(yj, 0, H - 1), np.clip(xi, 0, W - 1)]
    return out


def test_photographs_are_interpolated_exactly_on_quadratic_shading() -> None:
    # The cubic reproduces quadratics (Keys 1981): a smooth shading gradient is sampled exactly,
    # where a bilinear lookup would cut its curvature.
    mesh = square_mesh()
    cam = front_camera(64, 64, distance=10.0, f=100.0)
    yy, xx = np.mgrid[0:64, 0:64].astype(np.float64)
    shade = 0.2 + 0.6 * ((xx - 20) ** 2 + 0.5 * (yy - 40) ** 2 + 0.3 * xx * yy) / 6000.0
    image = np.repeat(shade[..., None], 3, axis=2).astype(np.float32)
    atlas = extract_atlas(mesh, [Photo("only", cam, image)], size=64, colour_consistency=False)
    rows, cols = np.nonzero(atlas.seen & (atlas.weight > 0.5))
    u, v = cols / 63.0, 1.0 - rows / 63.0
    px = cam.project(np.stack([-2 + 4 * u, -2 + 4 * v, np.zeros_like(u)], axis=1))
    x, y = px[:, 0], px[:, 1]
    inner = (x > 1) & (x < 62) & (y > 1) & (y < 62)
    truth = 0.2 + 0.6 * ((x - 20) ** 2 + 0.5 * (y - 40) ** 2 + 0.3 * x * y) / 6000.0
    np.testing.assert_allclose(atlas.texture[rows, cols, 0][inner], truth[inner], atol=1e-5)
    assert inner.sum() > 500


def test_blend_weights_are_normalised() -> None:
    mesh = square_mesh()
    cams = [front_camera(64, 64, distance=10.0, f=100.0), front_camera(64, 64, distance=12.0, f=120.0)]
    grey = [np.full((64, 64, 3), g, dtype=np.float32) for g in (0.2, 0.6)]
    atlas = extract_atlas(
        mesh,
        [Photo(f"p{k}", c, g) for k, (c, g) in enumerate(zip(cams, grey, strict=True))],
        size=32,
        colour_consistency=False,
    )
    inner = atlas.texture[atlas.seen]
    assert inner.min() >= 0.2 - 1e-6
    assert inner.max() <= 0.6 + 1e-6


def test_bad_input() -> None:
    mesh = square_mesh()
    cam = front_camera(64, 64, distance=10.0, f=100.0)
    with pytest.raises(InputError, match="is 32x32 but its camera is 64x64"):
        Photo("small", cam, np.zeros((32, 32, 3), dtype=np.float32))
    away = Camera.centred(np.eye(3), np.array([0.0, 0.0, -10.0]), 100.0, 64, 64)  # at z = 10, looking away
    with pytest.raises(InputError, match="sees nothing of the mesh"):
        extract_atlas(mesh, [Photo("away", away, np.zeros((64, 64, 3), dtype=np.float32))], size=32)
    no_uv = TexturedMesh(mesh.vertices, mesh.triangles, np.zeros((0, 2)), np.full((2, 3), -1))
    with pytest.raises(InputError, match="no texture coordinates"):
        extract_atlas(no_uv, [Photo("p", cam, np.zeros((64, 64, 3), dtype=np.float32))], size=32)


def test_a_person_mask_gives_the_background_no_weight() -> None:
    from facesynth.texture.weights import RAMP_PX, mask_feather

    mask = np.zeros((100, 120), dtype=bool)
    mask[20:80, 30:90] = True
    w = mask_feather(mask)
    assert np.all(w[~mask] == 0.0)
    assert w[50, 60] == 1.0  # deep inside
    assert 0.0 < w[20, 60] < 1.0  # at the outline: ramps in
    assert w[20 + int(RAMP_PX) + 2, 60] == 1.0
    assert np.all(mask_feather(np.ones((5, 5), dtype=bool)) == 1.0)
    assert np.all(mask_feather(np.zeros((5, 5), dtype=bool)) == 0.0)


def test_the_background_of_a_masked_photograph_never_reaches_the_texture() -> None:
    # Two photographs of the square: one red ("the wall") where its person mask says background,
    # one plain grey. Where the first's mask excludes the square, the texture is the second's.
    mesh = square_mesh()
    cams = [front_camera(64, 64, distance=10.0, f=100.0), front_camera(64, 64, distance=12.0, f=120.0)]
    wall = np.zeros((64, 64, 3), dtype=np.float32)
    wall[..., 0] = 1.0
    grey = np.full((64, 64, 3), 0.5, dtype=np.float32)
    plain = Photo("plain", cams[1], grey)

    def redness(mask: np.ndarray | None) -> np.ndarray:
        atlas = extract_atlas(
            mesh, [Photo("walled", cams[0], wall, mask=mask), plain], size=64, colour_consistency=False
        )
        return (atlas.texture[..., 0] - atlas.texture[..., 1])[atlas.inside]

    assert redness(None).mean() > 0.2  # without a mask the wall is blended in
    person = np.zeros((64, 64), dtype=bool)
    person[:, :2] = True  # the person is elsewhere: the square is background in this photograph
    np.testing.assert_allclose(redness(person), 0.0, atol=1e-6)
    half = np.zeros((64, 64), dtype=bool)
    half[:, :32] = True
    assert 0.0 < np.mean(redness(half) > 0.05) < np.mean(redness(None) > 0.05)
    with pytest.raises(InputError, match="mask: expected a \\(64, 64\\) bool array"):
        Photo("bad", cams[0], wall, mask=person[:10])


def test_push_pull_fills_smoothly_between_what_is_known() -> None:
    """Red known at the left edge, blue at the right: the fill between them ramps, without the
    flat squares a nearest-pixel pull leaves (steps of half the range at the middle)."""
    from facesynth.texture.atlas import push_pull_fill

    image = np.zeros((64, 64, 3))
    known = np.zeros((64, 64), dtype=bool)
    image[:, 0] = (1.0, 0.0, 0.0)
    image[:, -1] = (0.0, 0.0, 1.0)
    known[:, [0, -1]] = True
    push_pull_fill(image, known)
    assert np.array_equal(image[:, 0], np.tile([1.0, 0.0, 0.0], (64, 1)))  # known pixels kept
    steps = np.abs(np.diff(image[32, :, 0]))
    assert steps.max() < 0.15, steps.max()
    assert image[32, 16, 0] > image[32, 48, 0]  # redder nearer the red
