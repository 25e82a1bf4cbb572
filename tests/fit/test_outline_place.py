"""Placing a photograph by the head's outline (a view from behind)."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.fit.outline_place import person_by_colour, place_by_outline
from facesynth.fit.silhouette import head_triangles
from facesynth.images import Photo
from facesynth.render import rasterize
from facesynth.rotation import rotation_angle_deg

SIZE = 256
FOCAL = 700.0
DISTANCE_CM = 60.0
SKIN = np.array([0.8, 0.6, 0.5])
GREEN = np.array([0.1, 0.8, 0.2])
# From behind, the outline pins the camera to a few degrees (the head's outline changes little
# as it turns about its own axis).
MAX_ROTATION_ERROR_DEG = 6.0


def _camera(template, az: float, el: float) -> Camera:
    """Looking at the template's head from (azimuth, elevation), degrees (the face looks +z)."""
    centre = template.vertices[np.unique(head_triangles(template))].mean(axis=0)
    a, e = np.radians(az), np.radians(el)
    d = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
    z = -d
    x = np.cross([0.0, -1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return Camera.centred(R, -R @ (centre + DISTANCE_CM * d), FOCAL, SIZE, SIZE)


def _photo(template, name: str, az: float, el: float, seed: int) -> Photo:
    """The head (skin with some noise) over a green background, with its true camera and mask."""
    cam = _camera(template, az, el)
    cover = rasterize(cam, template.vertices, template.triangles).mask
    rng = np.random.default_rng(seed)
    image = np.where(cover[..., None], SKIN, GREEN) + 0.03 * rng.standard_normal((SIZE, SIZE, 3))
    return Photo(name=name, camera=cam, image=np.clip(image, 0, 1).astype(np.float32), mask=cover)


def _placed(template) -> list[Photo]:
    return [_photo(template, f"az{az:+.0f}", az, 0.0, k) for k, az in enumerate((-35.0, 0.0, 35.0))]


def test_a_view_from_behind_is_placed_by_its_outline(template) -> None:
    placed = _placed(template)
    back = _photo(template, "back", 180.0, 5.0, 9)
    chin = template.vertices[template.landmarks68[8]]
    found = place_by_outline(
        back.image, template.vertices, head_triangles(template), chin, placed, focal_px=FOCAL
    )
    assert found.failure is None
    assert found.camera is not None
    assert found.iou > 0.95
    # Its rotation relative to each placed camera, against the truth.
    for p in placed:
        err = rotation_angle_deg(found.camera.R @ p.camera.R.T, back.camera.R @ p.camera.R.T)
        assert err < MAX_ROTATION_ERROR_DEG, p.name
    assert np.linalg.norm(found.camera.centre - back.camera.centre) < 0.1 * DISTANCE_CM
    # The person it cut by colour is the head's coverage.
    assert (found.person & back.mask).sum() / (found.person | back.mask).sum() > 0.97


def test_what_has_no_head_outline_is_not_placed(template) -> None:
    placed = _placed(template)
    chin = template.vertices[template.landmarks68[8]]
    tris = head_triangles(template)
    rng = np.random.default_rng(1)
    y, x = np.mgrid[:SIZE, :SIZE]
    # A tall skin-coloured bar on the background: a person by colour, no head's outline.
    bar = (np.abs(x - 128) < 20) & (y > 20)
    image = np.where(bar[..., None], SKIN, GREEN) + 0.03 * rng.standard_normal((SIZE, SIZE, 3))
    found = place_by_outline(np.clip(image, 0, 1), template.vertices, tris, chin, placed, focal_px=FOCAL)
    assert found.camera is None
    assert "outline fits" in (found.failure or "")
    # Nothing of the person's colours at all.
    plain = np.clip(GREEN + 0.03 * rng.standard_normal((SIZE, SIZE, 3)), 0, 1)
    found = place_by_outline(plain, template.vertices, tris, chin, placed, focal_px=FOCAL)
    assert found.camera is None
    assert found.failure == "no person found by colour"


def test_person_by_colour_follows_the_references(template) -> None:
    placed = _placed(template)
    back = _photo(template, "back", 180.0, 0.0, 3)
    person = person_by_colour(back.image, [(p.image, p.mask) for p in placed])
    assert (person & back.mask).sum() / (person | back.mask).sum() > 0.97


def test_misuse_is_refused(template) -> None:
    placed = _placed(template)
    chin = template.vertices[template.landmarks68[8]]
    tris = head_triangles(template)
    image = placed[0].image
    with pytest.raises(InputError, match="focal_px"):
        place_by_outline(image, template.vertices, tris, chin, placed, focal_px=-1.0)
    unmasked = [Photo(name=p.name, camera=p.camera, image=p.image) for p in placed]
    with pytest.raises(InputError, match="person mask"):
        place_by_outline(image, template.vertices, tris, chin, unmasked, focal_px=FOCAL)
    with pytest.raises(InputError, match="image"):
        place_by_outline(image[..., 0], template.vertices, tris, chin, placed, focal_px=FOCAL)


def test_a_mask_the_user_drew_is_taken_as_given(template) -> None:
    """Against a background of the person's colours no cut by colour can work; the user's mask
    of the view from behind places it, with no placed photograph's mask needed."""
    placed = [Photo(name=p.name, camera=p.camera, image=p.image) for p in _placed(template)]
    back = _photo(template, "back", 180.0, 5.0, 9)
    skin_wall = np.full_like(back.image, SKIN.astype(np.float32))
    chin = template.vertices[template.landmarks68[8]]
    tris = head_triangles(template)
    found = place_by_outline(
        skin_wall, template.vertices, tris, chin, placed, focal_px=FOCAL, person=back.mask
    )
    assert found.camera is not None
    err = rotation_angle_deg(found.camera.R @ placed[1].camera.R.T, back.camera.R @ placed[1].camera.R.T)
    assert err < MAX_ROTATION_ERROR_DEG
    with pytest.raises(InputError, match="person"):
        place_by_outline(
            skin_wall, template.vertices, tris, chin, placed, focal_px=FOCAL, person=back.mask[:9]
        )
