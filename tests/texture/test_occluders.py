"""Hair in front of the skin in one photograph is not painted onto the skin another sees bare."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.render import TexturedMesh, rasterize, render_textured
from facesynth.rotation import view_direction, view_rotation
from facesynth.texture import Photo
from facesynth.texture.atlas import prepare_views
from facesynth.texture.materials import extract_material_textures
from facesynth.texture.occluders import NECK_CM, occluder_candidates, reject_occluders

SKIN = np.array([0.78, 0.58, 0.48])
HAIR = np.array([0.10, 0.07, 0.05])
# The mean colour over the hidden cheek, rendered from the side that sees it bare, may differ
# from the skin's by this much (linear colour, per channel).
SKIN_TOLERANCE = 0.02


def camera(az: float, el: float) -> Camera:
    R = view_rotation(az, el)
    centre = np.array([0.0, 2.0, 4.0]) + 60.0 * view_direction(az, el)
    return Camera.centred(R, -R @ centre, 1800.0, 384, 384)


@pytest.fixture(scope="module")
def scene(template):
    """The template in skin with a mild mottle, photographed from the front and both sides."""
    mesh = TexturedMesh.from_template(template)
    rng = np.random.default_rng(3)
    names = {name for name, _, _ in mesh.texture_groups()}
    mottle = gaussian_filter(rng.normal(0, 0.03, (128, 128, 3)), (4, 4, 0))
    truth = {n: np.clip(SKIN + mottle, 0, 1).astype(np.float32) for n in names}
    cand = occluder_candidates(template, mesh.triangles)
    # One side of the lower face and neck (the template's +x), where a bob's hair hangs.
    side = template.vertices[mesh.triangles, 0].mean(axis=1) > 4.0
    covered = cand & side
    cams = {"left": camera(-40, 0), "front": camera(0, 0), "right": camera(40, 0)}
    images = {
        k: render_textured(c, mesh, truth, supersample=2)[0].astype(np.float32) for k, c in cams.items()
    }
    return mesh, truth, cams, images, covered


def _hide(cam: Camera, image: np.ndarray, mesh: TexturedMesh, covered: np.ndarray) -> np.ndarray:
    """``image`` with hair painted over the ``covered`` triangles it sees."""
    frag = rasterize(cam, mesh.vertices, mesh.triangles)
    hit = frag.mask & covered[np.maximum(frag.triangle, 0)]
    out = image.copy()
    out[hit] = HAIR
    return out


def _bare_side(cams: dict[str, Camera], mesh: TexturedMesh, covered: np.ndarray) -> str:
    seen = {}
    for k in ("left", "right"):
        frag = rasterize(cams[k], mesh.vertices, mesh.triangles)
        seen[k] = int((frag.mask & covered[np.maximum(frag.triangle, 0)]).sum())
    return max(seen, key=lambda k: seen[k])


def _covered_colour(mesh, textures, cam, covered) -> np.ndarray:
    got, _ = render_textured(cam, mesh, {n: t.texture for n, t in textures.items()})
    frag = rasterize(cam, mesh.vertices, mesh.triangles)
    region = frag.mask & covered[np.maximum(frag.triangle, 0)]
    assert region.sum() > 500
    out: np.ndarray = got[region].mean(axis=0)
    return out


def test_hair_in_one_photograph_leaves_the_skin_another_sees(template, scene) -> None:
    mesh, _, cams, images, covered = scene
    bare = _bare_side(cams, mesh, covered)
    hidden = {k: _hide(c, images[k], mesh, covered) if k == "front" else images[k] for k, c in cams.items()}
    photos = [Photo(k, c, hidden[k]) for k, c in cams.items()]
    cand = occluder_candidates(template, mesh.triangles)
    plain = extract_material_textures(mesh, photos, size=256, colour_consistency=False)
    judged = extract_material_textures(
        mesh, photos, size=256, colour_consistency=False, occluder_triangles=cand
    )
    look = cams[bare]
    before = _covered_colour(mesh, plain, look, covered)
    after = _covered_colour(mesh, judged, look, covered)
    # Blended as the paper does, the hair darkens the cheek; judged, the cheek is skin again.
    assert np.abs(before - SKIN).max() > 3 * SKIN_TOLERANCE
    np.testing.assert_allclose(after, SKIN, atol=SKIN_TOLERANCE)
    rejection = reject_occluders(mesh, prepare_views(mesh, photos), cand)
    assert rejection.dropped["front"] > 0
    assert rejection.dropped[bare] == 0


def test_what_every_photograph_sees_is_kept(template, scene) -> None:
    # A beard (or a shadow) is dark in every photograph: no photograph is dropped for it.
    mesh, _, cams, images, covered = scene
    photos = [Photo(k, c, _hide(c, images[k], mesh, covered)) for k, c in cams.items()]
    cand = occluder_candidates(template, mesh.triangles)
    plain = extract_material_textures(mesh, photos, size=256, colour_consistency=False)
    judged = extract_material_textures(
        mesh, photos, size=256, colour_consistency=False, occluder_triangles=cand
    )
    look = cams[_bare_side(cams, mesh, covered)]
    before = _covered_colour(mesh, plain, look, covered)
    after = _covered_colour(mesh, judged, look, covered)
    assert np.all(after < SKIN - 0.3)
    np.testing.assert_allclose(after, before, atol=SKIN_TOLERANCE)


def test_one_photograph_is_never_judged(template, scene) -> None:
    mesh, _, cams, images, covered = scene
    photo = Photo("front", cams["front"], _hide(cams["front"], images["front"], mesh, covered))
    cand = occluder_candidates(template, mesh.triangles)
    rejection = reject_occluders(mesh, prepare_views(mesh, [photo]), cand)
    assert rejection.dropped == {"front": 0}
    assert np.all(rejection.triangle_photos == 1)


def test_candidates_are_skin_below_the_brows_away_from_the_features(template) -> None:
    mesh = TexturedMesh.from_template(template)
    cand = occluder_candidates(template, mesh.triangles)
    v = template.vertices
    marks = np.asarray(template.landmarks68)
    assert 0 < cand.sum() < len(cand)
    centre_y = v[mesh.triangles[cand]].mean(axis=1)[:, 1]
    assert centre_y.max() < v[marks[17:27], 1].min()
    assert centre_y.min() > v[marks[8], 1] - NECK_CM
    # No candidate touches the lips, the nose or the eyes.
    for i in (30, 36, 45, 48, 54, 62):
        d = np.linalg.norm(v[mesh.triangles[cand]] - v[marks[i]], axis=2).min()
        assert d > 0.99
    eyes = np.zeros(template.n_vertices, dtype=bool)
    eyes[template.region("eyeballs")] = True
    assert not eyes[mesh.triangles[cand]].any()


def test_bad_arguments_are_named(template, scene) -> None:
    mesh, _, cams, images, _ = scene
    views = prepare_views(mesh, [Photo("front", cams["front"], images["front"])])
    with pytest.raises(InputError, match="candidates"):
        reject_occluders(mesh, views, np.zeros(3, dtype=bool))
    with pytest.raises(InputError, match="triangle_photos"):
        reject_occluders(mesh, views, np.zeros(len(mesh.triangles), dtype=bool), np.ones(2, dtype=np.int64))
    with pytest.raises(InputError, match="triangles"):
        occluder_candidates(template, np.array([[0, 1, template.n_vertices]]))
