"""Colour consistency: each photograph's exposure and white balance from the overlaps' means."""

from __future__ import annotations

import numpy as np

from facesynth.texture.consistency import colour_corrections

# Gains recovered within this (relative), however far out of register the photographs are.
GAIN_TOL = 0.02


TRUE_GAIN = np.array([[1.0, 1.0, 1.0], [0.8, 0.8, 0.8], [1.2, 1.0, 0.9]])


def _strip() -> np.ndarray:
    """(3, n, 3) one textured strip seen by three photographs, the second and third 5 and 9
    points out of register and exposed as ``TRUE_GAIN`` says."""
    rng = np.random.default_rng(0)
    n = 4000
    base = np.clip(0.5 + 0.3 * np.sin(np.arange(n)[:, None] / 3.0 + np.array([0.0, 1.0, 2.0])), 0, 1)
    base = base + rng.normal(0.0, 0.05, base.shape)
    return np.stack([np.roll(base, s, axis=0) * g for s, g in zip((0, 5, 9), TRUE_GAIN, strict=True)])


def test_gains_survive_misregistration() -> None:
    """The corrections undo the exposures up to one common factor (a point-by-point fit would
    shrink the gains toward the mean instead), and that factor is the photographs' average
    exposure: the gains' geometric mean, weighted by each photograph's share, is 1."""
    colours = _strip()
    weights = np.ones((3, colours.shape[1]))
    weights[0] *= 2.0
    corr = colour_corrections(["a", "b", "c"], weights, colours)
    corrected = np.array([corr[name][0] * TRUE_GAIN[k] for k, name in enumerate("abc")])
    assert np.allclose(corrected / corrected[0], 1.0, rtol=GAIN_TOL), corrected
    share = np.array([2.0, 1.0, 1.0]) / 4.0
    log_mean = share @ np.log(np.array([corr[name][0] for name in "abc"]))
    assert np.allclose(log_mean, 0.0, atol=1e-9)
    assert all(np.array_equal(corr[name][1], np.zeros(3)) for name in "abc")


def test_the_texture_does_not_jump_when_another_photograph_has_the_most_weight() -> None:
    """Which photograph sees most of the surface can change with a small change of the mesh;
    the overall colour must not jump with it (it did by the photographs' exposure difference
    while the one with the most weight kept its colours)."""
    colours = _strip()
    weights = np.ones((3, colours.shape[1]))
    first, second = weights.copy(), weights.copy()
    first[0] *= 1.01  # a has the most weight
    second[1] *= 1.01  # now b has
    g1 = colour_corrections(["a", "b", "c"], first, colours)
    g2 = colour_corrections(["a", "b", "c"], second, colours)
    for name in "abc":
        assert np.allclose(g1[name][0], g2[name][0], rtol=0.01), name


def test_photographs_that_do_not_overlap_stay_as_they_are() -> None:
    colours = np.random.default_rng(1).random((2, 100, 3))
    weights = np.zeros((2, 100))
    weights[0, :50] = 1.0
    weights[1, 50:] = 1.0
    corr = colour_corrections(["a", "b"], weights, colours)
    assert all(np.array_equal(g, np.ones(3)) and np.array_equal(o, np.zeros(3)) for g, o in corr.values())
