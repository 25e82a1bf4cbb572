"""The skin no photograph saw, filled over the surface (facesynth.texture.fill)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.texture.fill import fill_trust, harmonic_fill, surface_fill

# Solver accuracy of the sparse harmonic solve.
TOL = 1e-9


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A triangulated n x n grid of vertices: (vertices (n*n, 3), triangles)."""
    y, x = np.mgrid[:n, :n]
    verts = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1).astype(float)
    tris = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            tris += [[a, a + 1, a + n], [a + 1, a + n + 1, a + n]]
    return verts, np.array(tris)


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_a_constant_colour_fills_as_itself(r: float, g: float, b: float) -> None:
    verts, tris = _grid(6)
    known = verts[:, 0] < 2  # two columns seen
    values = np.where(known[:, None], [r, g, b], 0.0)
    out = harmonic_fill(tris, values, known, np.ones(len(verts), bool))
    assert np.allclose(out, [r, g, b], atol=TOL)


def test_the_fill_is_the_interpolation_between_what_was_seen() -> None:
    """Seen at the left and right edges (0 and 1): the seen colours are kept exactly, and
    between them the fill rises from one to the other, within their range (the maximum
    principle), half-way in the middle (the grid is symmetric under a half turn)."""
    verts, tris = _grid(9)
    known = (verts[:, 0] == 0) | (verts[:, 0] == 8)
    values = np.zeros((len(verts), 3))
    values[verts[:, 0] == 8] = 1.0
    out = harmonic_fill(tris, values, known, np.ones(len(verts), bool))
    assert np.allclose(out[known], values[known])
    ramp = out[:, 0].reshape(9, 9)
    assert np.all(np.diff(ramp, axis=1) > 0)
    assert np.all((ramp >= 0) & (ramp <= 1))
    assert ramp[:, 4].mean() == pytest.approx(0.5, abs=1e-9)


def test_outside_the_region_nothing_and_an_unreachable_island_takes_the_mean() -> None:
    verts, tris = _grid(5)
    far = np.array([[10.0, 0, 0], [11.0, 0, 0], [10.0, 1.0, 0]])
    verts = np.concatenate([verts, far])
    tris = np.concatenate([tris, [[25, 26, 27]]])
    known = np.zeros(len(verts), bool)
    known[[0, 24]] = True
    values = np.zeros((len(verts), 3))
    values[24] = 1.0
    region = np.ones(len(verts), bool)
    region[12] = False
    out = harmonic_fill(tris, values, known, region)
    assert np.all(np.isnan(out[12]))
    assert np.allclose(out[25:], 0.5)  # mean of the two seen colours
    assert np.all(np.isfinite(np.delete(out, 12, axis=0)))


def test_surface_fill_keeps_only_well_seen_vertices() -> None:
    verts, tris = _grid(4)
    weights = np.full(len(verts), 0.05)
    weights[:4] = 0.9
    colours = np.full((len(verts), 3), 0.2)
    colours[4:] = 0.9  # what the barely seen vertices show (the wall, say) is not kept
    fill = surface_fill(tris, weights, colours, np.ones(len(verts), bool))
    assert fill.known.sum() == 4
    assert np.allclose(fill.colours, 0.2)


def test_the_trust_ramps_from_unseen_to_well_seen() -> None:
    t = fill_trust(np.array([0.0, 0.05, 0.15, 0.3, 2.0]))
    assert t[0] == 0.0
    assert t[-2] == t[-1] == 1.0
    assert np.all(np.diff(t) >= 0)


def test_misuse_is_refused() -> None:
    verts, tris = _grid(3)
    n = len(verts)
    with pytest.raises(InputError, match="triangles"):
        harmonic_fill(tris + 100, np.zeros((n, 3)), np.ones(n, bool), np.ones(n, bool))
    with pytest.raises(InputError, match="known"):
        harmonic_fill(tris, np.zeros((n, 3)), np.ones(n - 1, bool), np.ones(n, bool))
    with pytest.raises(InputError, match="known_weight"):
        surface_fill(tris, np.ones(n), np.zeros((n, 3)), np.ones(n, bool), known_weight=0.0)
