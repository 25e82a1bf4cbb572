"""The multi-band blend: detail from the best-placed photographs, the low band blended (§3.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.project.holdout import gradient_energy
from facesynth.render import rasterize, render_textured
from facesynth.rotation import rodrigues
from facesynth.synth.scan import lps_scene
from facesynth.texture import extract_atlas, split_bands
from facesynth.texture.atlas import blend_points, prepare_views, texel_surface
from facesynth.texture.metrics import psnr

# Cameras turned by this much (a few pixels at the face) stand for the misregistration of
# recovered cameras and shapes.
MISREGISTRATION_DEG = 0.35
# The multi-band texture is sharper than the paper's average (gradient energy ratio) ...
MIN_SHARPER = 1.05
# ... and reproduces the held-out view no worse than it, within this (dB).
PSNR_SLACK_DB = 0.3


@given(st.floats(0.5, 6.0), st.integers(0, 2**31 - 1))
def test_the_bands_add_up_to_the_image(sigma: float, seed: int) -> None:
    image = np.random.default_rng(seed).random((24, 20, 3), dtype=np.float32)
    low, detail = split_bands(image, sigma)
    assert np.allclose(low + detail, image, atol=1e-6)


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return lps_scene(((-30.0, 5.0), (-10.0, -4.0), (10.0, 6.0), (30.0, -3.0), (0.0, 2.0)), size=512)


def test_one_photograph_gives_the_same_texture_either_way(scene) -> None:  # type: ignore[no-untyped-def]
    """The detail and low band of one photograph add back up to it: nothing to choose between."""
    photo = scene.photos[2]
    surface = texel_surface(scene.mesh, 256)
    views = prepare_views(scene.mesh, [photo])
    w_p, c_p, _ = blend_points(surface.points, surface.normals, views, blend="paper")
    w_m, c_m, _ = blend_points(surface.points, surface.normals, views, blend="multiband")
    assert np.allclose(w_p, w_m, rtol=1e-6)  # float32 per-view weights in the bands
    assert np.allclose(c_p, c_m, atol=1e-5)


@pytest.mark.slow
def test_misregistered_photographs_blend_sharper_in_bands(scene) -> None:  # type: ignore[no-untyped-def]
    """Four photographs whose cameras are slightly off: the paper's average ghosts the detail;
    the multi-band blend keeps it, and re-renders a held-out view at least as faithfully."""
    rng = np.random.default_rng(1)
    train = []
    for photo in scene.photos[:4]:
        turn = rodrigues(np.radians(MISREGISTRATION_DEG) * rng.normal(size=3) / np.sqrt(3))
        train.append(Photo(photo.name, photo.camera.replace(R=turn @ photo.camera.R), photo.image))
    held = scene.photos[4]
    frag = rasterize(held.camera, scene.mesh.vertices, scene.mesh.triangles)
    pts = frag.interpolate(scene.mesh.vertices, scene.mesh.triangles)
    face = frag.mask & (pts[..., 2] > -2.0) & (pts[..., 1] > -12.0) & (pts[..., 1] < 8.0)
    renders = {}
    for blend in ("paper", "multiband"):
        atlas = extract_atlas(scene.mesh, train, size=1024, blend=blend)  # type: ignore[arg-type]
        renders[blend], _ = render_textured(held.camera, scene.mesh, atlas.texture)
    sharp = {b: gradient_energy(r, face) / gradient_energy(held.image, face) for b, r in renders.items()}
    assert sharp["multiband"] >= MIN_SHARPER * sharp["paper"], sharp
    db = {b: psnr(r, held.image, face) for b, r in renders.items()}
    assert db["multiband"] >= db["paper"] - PSNR_SLACK_DB, db


def test_an_unknown_blend_is_refused(scene) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="blend"):
        extract_atlas(scene.mesh, scene.photos[:1], size=64, blend="median")  # type: ignore[arg-type]
