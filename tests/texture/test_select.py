"""The selection blend: each patch of the surface from its best photograph, cross-faded at the
borders (view selection, Lempitsky & Ivanov 2007; beyond the paper's §3.2 average)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.synth.scan import lps_scene
from facesynth.texture.atlas import (
    SELECT_FADE_CM,
    _SurfaceSmoother,
    blend_points,
    prepare_views,
    texel_surface,
)

# Shares of a partition add up to one (float32 grid).
SHARE_ATOL = 1e-4
# Colours are sampled in float32.
COLOUR_ATOL = 1e-5


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return lps_scene(((-30.0, 5.0), (0.0, -4.0), (30.0, 3.0)), size=256)


@settings(deadline=None, max_examples=25)
@given(st.integers(0, 2**31 - 1), st.integers(2, 5), st.floats(0.1, 1.0))
def test_the_shares_of_a_partition_add_up_to_one(seed: int, labels: int, sigma: float) -> None:
    rng = np.random.default_rng(seed)
    points = rng.random((400, 3)) * 5.0
    label = rng.integers(0, labels, len(points))
    share = _SurfaceSmoother(points, sigma)
    shares = np.array([share(label == k) for k in range(labels)])
    assert np.all((shares >= 0.0) & (shares <= 1.0))
    assert np.allclose(shares.sum(axis=0), 1.0, atol=SHARE_ATOL)
    assert np.allclose(share(np.ones(len(points), dtype=bool)), 1.0, atol=SHARE_ATOL)
    assert np.all(share(np.zeros(len(points), dtype=bool)) == 0.0)


def test_a_share_fades_over_the_stated_width() -> None:
    """A half-plane indicator on a plane of points: half way at the border, about 1 beyond three
    widths on its side, about 0 on the other (a Gaussian's cumulative profile)."""
    g = np.arange(-3.0, 3.0, 0.05)
    x, y = np.meshgrid(g, g)
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    share = _SurfaceSmoother(points, SELECT_FADE_CM)(points[:, 0] > 0)
    centre = np.abs(points[:, 1]) < 1.0
    far = 3 * SELECT_FADE_CM + 0.1
    assert np.all(share[centre & (points[:, 0] > far)] > 0.99)
    assert np.all(share[centre & (points[:, 0] < -far)] < 0.01)
    middle = share[centre & (np.abs(points[:, 0] - 0.025) < 0.03)]
    assert np.all(np.abs(middle - 0.5) < 0.1), middle


def test_one_photograph_gives_the_papers_texture(scene) -> None:  # type: ignore[no-untyped-def]
    surface = texel_surface(scene.mesh, 128)
    views = prepare_views(scene.mesh, scene.photos[1:2])
    w_p, c_p, _ = blend_points(surface.points, surface.normals, views, blend="paper")
    w_s, c_s, _ = blend_points(surface.points, surface.normals, views, blend="select")
    assert np.allclose(w_p, w_s, rtol=1e-6)
    assert np.allclose(c_p, c_s, atol=COLOUR_ATOL)


def test_inside_a_patch_the_colour_is_its_photographs_alone(scene) -> None:  # type: ignore[no-untyped-def]
    """Three photographs told apart by their colour (each tinted its own way, no colour
    correction): away from the patches' borders a texel's colour is exactly its best
    photograph's, where the paper's average mixes the tints; the total weight is the paper's."""
    tints = (np.array([1.0, 0.6, 0.6]), np.array([0.6, 1.0, 0.6]), np.array([0.6, 0.6, 1.0]))
    photos = [
        replace(p, image=(p.image * t).astype(np.float32)) for p, t in zip(scene.photos, tints, strict=True)
    ]
    surface = texel_surface(scene.mesh, 256)
    views = prepare_views(scene.mesh, photos)
    same = {p.name: (np.ones(3), np.zeros(3)) for p in photos}
    w_p, c_p, _ = blend_points(surface.points, surface.normals, views, blend="paper", corrections=same)
    w_s, c_s, _ = blend_points(surface.points, surface.normals, views, blend="select", corrections=same)
    assert np.allclose(w_p, w_s, rtol=1e-6)
    alone = [
        blend_points(surface.points, surface.normals, [v], blend="paper", corrections=same) for v in views
    ]
    seen = w_s > 1e-3
    own = np.array([w for w, _, _ in alone])
    best = own.argmax(axis=0)
    share = _SurfaceSmoother(surface.points, SELECT_FADE_CM)
    whole = np.ones(len(best), dtype=bool)
    for k in range(len(views)):
        whole &= (share(best == k) > 1 - 1e-6) | (share(best == k) < 1e-6)
    inside = seen & whole
    assert inside[seen].mean() > 0.5  # most of the seen surface lies inside a patch
    colour_s = c_s[inside] / w_s[inside, None]
    idx = np.flatnonzero(inside)
    colour_best = np.array([alone[k][1][i] / alone[k][0][i] for i, k in zip(idx, best[idx], strict=True)])
    assert np.allclose(colour_s, colour_best, atol=1e-4)
    mixed = c_p[inside] / w_p[inside, None]
    assert np.abs(mixed - colour_best).max() > 0.05  # the paper's average does mix them


def test_no_points_blend_to_nothing(scene) -> None:  # type: ignore[no-untyped-def]
    views = prepare_views(scene.mesh, scene.photos[:1])
    w, c, _ = blend_points(np.zeros((0, 3)), np.zeros((0, 3)), views, blend="select")
    assert w.shape == (0,)
    assert c.shape == (0, 3)
