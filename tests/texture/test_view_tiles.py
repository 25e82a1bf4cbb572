"""Per-photograph face tiles for view-dependent rendering (§3.3), on the ICT template."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.render import TexturedMesh, render_textured
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import Template
from facesynth.template.regions import face_centre
from facesynth.texture import Photo, ViewTiles, view_tiles
from facesynth.texture.atlas import blend_points, finish_texture, prepare_views, texel_surface

SIZE = 64
Scene = tuple[TexturedMesh, list[Photo]]


def _camera(az: float, el: float) -> Camera:
    R = view_rotation(az, el)
    centre = np.array([0.0, 2.0, 4.0]) + 60.0 * view_direction(az, el)
    return Camera.centred(R, -R @ centre, 600.0, 128, 128)


@pytest.fixture(scope="module")
def scene(template: Template) -> Scene:
    mesh = TexturedMesh.from_template(template)
    rng = np.random.default_rng(0)
    skin = np.clip(gaussian_filter(rng.uniform(0, 1, (64, 64, 3)), (3, 3, 0)) * 2 - 0.5, 0, 1)
    photos = []
    for k, (az, el) in enumerate([(-40, 5), (0, 0), (35, -5)]):
        cam = _camera(az, el)
        image, _ = render_textured(cam, mesh, skin.astype(np.float32) * (0.8 + 0.1 * k))
        photos.append(Photo(f"view{k}", cam, image.astype(np.float32)))
    return mesh, photos


def _old_loop(mesh: TexturedMesh, photos: list[Photo], size: int) -> list[np.ndarray]:
    """The loop as it stood in ``project/view_textures.py`` before it moved to the texture stage."""
    groups = {name: (tris, u) for name, tris, u in mesh.texture_groups()}
    tris, u_offset = groups["M_Face"]
    surface = texel_surface(mesh, size, triangles=tris, uv_offset=u_offset)
    views = prepare_views(mesh, photos)
    _, _, corrections = blend_points(surface.points, surface.normals, views)
    tiles = []
    for k, photo in enumerate(photos):
        acc_w, acc_c, _ = blend_points(
            surface.points, surface.normals, [views[k]], corrections={photo.name: corrections[photo.name]}
        )
        texture, seen, weight = finish_texture(surface.flat, acc_w, acc_c, size)
        alpha = np.clip(weight, 0.0, 1.0) * seen
        tiles.append(np.concatenate([texture, alpha[:, :, None]], axis=2))
    return tiles


def test_the_tiles_are_what_the_studio_computed(template: Template, scene: Scene) -> None:
    mesh, photos = scene
    centre = face_centre(mesh.vertices, template.regions)
    got = view_tiles(mesh, photos, size=SIZE, material="M_Face", centre=centre)
    assert isinstance(got, ViewTiles)
    assert got.views == ("view0", "view1", "view2")
    expect = _old_loop(mesh, photos, SIZE)
    assert len(got.tiles) == len(expect)
    for tile, old in zip(got.tiles, expect, strict=True):
        assert tile.shape == (SIZE, SIZE, 4)
        assert tile.dtype == old.dtype
        np.testing.assert_array_equal(tile, old)
    # Each photograph sees some of the face, weighted in [0, 1].
    for tile in got.tiles:
        assert tile[..., 3].min() >= 0.0
        assert tile[..., 3].max() <= 1.0
        assert (tile[..., 3] > 0).mean() > 0.05
    for photo, d in zip(photos, got.directions, strict=True):
        old_d = photo.camera.centre - centre
        np.testing.assert_array_equal(d, old_d / np.linalg.norm(old_d))


def test_an_unknown_material_or_no_photograph_is_an_input_error(template: Template, scene: Scene) -> None:
    mesh, photos = scene
    centre = face_centre(mesh.vertices, template.regions)
    with pytest.raises(InputError, match=r"material: the mesh has no 'M_Nose' material"):
        view_tiles(mesh, photos, size=SIZE, material="M_Nose", centre=centre)
    with pytest.raises(InputError, match="photos: need at least one photograph"):
        view_tiles(mesh, [], size=SIZE, material="M_Face", centre=centre)
