"""The multi-band blend: detail from the best-placed photographs, the low band blended (§3.2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.images import save_image
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check
from facesynth.synth.scan import lps_scene
from facesynth.texture import extract_atlas, split_bands
from facesynth.texture.atlas import blend_points, prepare_views, texel_surface

# The multi-band texture is sharper than the paper's average (held-out gradient energy ratio;
# benchmarks/accuracy_many_views.py measured 0.802 against 0.744 from 3 views; this test's build
# 0.912 against 0.884 with dlib's landmarks since the skin fill and the outline's colour trust,
# 0.900 against 0.830 before them; with MediaPipe's, 0.946 against 0.934: the better the
# photographs are in register, the less the paper's average blurs and the less there is to
# gain; 0.961 against 0.935 since the bands are split on the surface) ...
MIN_SHARPER = 1.005
# ... keeps most of the photograph's gradient energy in the inner face ...
MIN_SHARPNESS = 0.94
# ... and reproduces the held-out view no worse than it, within this (dB). The selection blend
# (each patch from its best photograph alone) is sharper than the paper's too, by the same
# factor (measured on this test's build: 0.958, 27.09 dB; the multi-band 0.961, 27.10 dB).
PSNR_SLACK_DB = 0.3
# With the photographs in perfect register the multi-band blend must not lose to the paper's
# average: sharpness (ratio) and PSNR (dB) within these.
IN_REGISTER_SLACK = 0.005
IN_REGISTER_SLACK_DB = 0.1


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
def test_a_built_head_textures_sharper_in_bands(scene, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The LPS scan built from three of its renders (cameras and shape recovered, a few pixels
    out of register), rendered into a fourth: the multi-band texture keeps more of the detail
    than the paper's average, and reproduces the view as faithfully; so does the selection blend."""
    files = []
    for photo in scene.photos:
        files.append(tmp_path / f"{photo.name}.png")
        save_image(files[-1], photo.image)
    root = tmp_path / "lps"
    init_project(root, subject="lps")
    add_photos(root, "neutral", [files[0], files[2], files[3]])
    report = build_project(root)
    assert report.ok, report.failed
    scores = {
        b: holdout_check(root, "neutral", files[4], blend=b).scores["fit"]
        for b in ("paper", "multiband", "select")
    }
    sharp = {b: s.sharpness for b, s in scores.items()}
    assert sharp["multiband"] >= MIN_SHARPER * sharp["paper"], sharp
    assert sharp["multiband"] >= MIN_SHARPNESS, sharp
    db = {b: s.psnr_db for b, s in scores.items()}
    assert db["multiband"] >= db["paper"] - PSNR_SLACK_DB, db
    assert sharp["select"] >= MIN_SHARPER * sharp["paper"], sharp
    assert db["select"] >= db["paper"] - PSNR_SLACK_DB, db


def test_an_unknown_blend_is_refused(scene) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="blend"):
        extract_atlas(scene.mesh, scene.photos[:1], size=64, blend="median")  # type: ignore[arg-type]


@pytest.mark.slow
def test_in_register_the_bands_lose_nothing(scene) -> None:  # type: ignore[no-untyped-def]
    """The scan's own mesh and true cameras (photographs in perfect register): the multi-band
    texture rendered into a held-out view is as sharp and as faithful as the paper's average,
    which has nothing to blur there. (Bands split in each photograph's own pixels did not add
    back up: a Gaussian of a few pixels covers more of the surface in an oblique photograph, so
    the render lost 1.3 dB to the paper's here.)"""
    import cv2

    from facesynth.render import render_textured
    from facesynth.texture.metrics import gradient_energy, psnr

    held = scene.photos[4]
    renders = {}
    for blend in ("paper", "multiband"):
        tex = extract_atlas(scene.mesh, scene.photos[:4], size=1024, blend=blend).texture
        renders[blend], coverage = render_textured(held.camera, scene.mesh, tex)
    # The covered face and head away from the outline (where the background comes in).
    inside = cv2.erode((coverage > 0.99).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    sharp = {b: gradient_energy(r, inside) / gradient_energy(held.image, inside) for b, r in renders.items()}
    db = {b: psnr(r, held.image, inside) for b, r in renders.items()}
    assert sharp["multiband"] >= sharp["paper"] - IN_REGISTER_SLACK, sharp
    assert db["multiband"] >= db["paper"] - IN_REGISTER_SLACK_DB, db
