"""Placing a photograph without a readable face by feature matches lifted onto the mesh."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.pose.place import AFFINE_PLACE_OPTIONS, PlaceOptions, place_photo
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import load_lps_head
from tests.pose.helpers import render_lps

pytestmark = pytest.mark.slow

SIZE = 512
# A profile placed against renders of the true surface: its camera this near the truth.
MAX_ROTATION_ERR_DEG = 0.5
MAX_CENTRE_ERR_CM = 1.0
MAX_RMS_PX = 1.5


def _render(az: float, el: float) -> Photo:
    return render_lps(az, el, SIZE)[0]


@pytest.fixture(scope="module")
def placed() -> list[Photo]:
    return [_render(0.0, 5.0), _render(35.0, -3.0)]


def test_a_profile_is_placed_from_its_neighbours(placed: list[Photo]) -> None:
    mesh, _ = load_lps_head()
    target = _render(70.0, 2.0)
    result = place_photo(
        target.image, mesh.vertices, mesh.triangles, placed, focal_px=target.camera.f, name="profile"
    )
    assert result.failure is None
    assert result.camera is not None
    assert result.inliers >= 100
    assert result.per_view["az+35"] > result.per_view["az+0"]  # the nearer view shares more
    assert result.rms_px < MAX_RMS_PX
    assert rotation_angle_deg(result.camera.R, target.camera.R) < MAX_ROTATION_ERR_DEG
    assert np.linalg.norm(result.camera.centre - target.camera.centre) < MAX_CENTRE_ERR_CM


def test_a_back_view_is_placed_by_affine_features() -> None:
    # 90 degrees from both profiles: plain SIFT finds a dozen right matches among a hundred,
    # ASIFT's tilted views several times as many.
    mesh, _ = load_lps_head()
    profiles = [_render(-90.0, 2.0), _render(90.0, -2.0)]
    target = _render(180.0, 5.0)
    args = (target.image, mesh.vertices, mesh.triangles, profiles)
    plain = place_photo(*args, focal_px=target.camera.f, name="back")
    assert plain.camera is None
    cache: dict = {}
    result = place_photo(*args, focal_px=target.camera.f, options=AFFINE_PLACE_OPTIONS, cache=cache)
    assert result.failure is None
    assert result.camera is not None
    assert result.inliers >= 3 * max(plain.inliers, 1)
    assert rotation_angle_deg(result.camera.R, target.camera.R) < MAX_ROTATION_ERR_DEG
    assert np.linalg.norm(result.camera.centre - target.camera.centre) < MAX_CENTRE_ERR_CM
    # The profiles' features are kept: a second call gives the same camera.
    assert set(cache) == {("az-90", 2), ("az+90", 2)}
    again = place_photo(*args, focal_px=target.camera.f, options=AFFINE_PLACE_OPTIONS, cache=cache)
    assert again.camera is not None
    assert again.inliers == result.inliers


def test_a_photograph_that_shares_nothing_is_not_placed(placed: list[Photo]) -> None:
    mesh, _ = load_lps_head()
    rng = np.random.default_rng(0)
    noise = rng.random((SIZE, SIZE, 3)).astype(np.float32)  # features, but none of this head
    result = place_photo(noise, mesh.vertices, mesh.triangles, placed, focal_px=1000.0)
    assert result.camera is None
    assert result.failure is not None
    assert "agree" in result.failure or "matches" in result.failure
    plain = np.full((SIZE, SIZE, 3), 0.5, dtype=np.float32)
    result = place_photo(plain, mesh.vertices, mesh.triangles, placed, focal_px=1000.0)
    assert result.camera is None
    assert "too plain" in (result.failure or "")


def test_misuse_is_named(placed: list[Photo]) -> None:
    mesh, _ = load_lps_head()
    image = placed[0].image
    with pytest.raises(InputError, match="no placed photographs"):
        place_photo(image, mesh.vertices, mesh.triangles, [], focal_px=1000.0)
    with pytest.raises(InputError, match="focal_px"):
        place_photo(image, mesh.vertices, mesh.triangles, placed, focal_px=-1.0)
    with pytest.raises(InputError, match="expected an"):
        place_photo(image[..., 0], mesh.vertices, mesh.triangles, placed, focal_px=1000.0)
    with pytest.raises(InputError, match="ratio"):
        PlaceOptions(ratio=1.5)
    with pytest.raises(InputError, match="affine_tilts"):
        PlaceOptions(affine_tilts=9)
