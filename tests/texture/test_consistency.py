"""Colour consistency: each photograph's exposure and white balance from the overlaps' means."""

from __future__ import annotations

import numpy as np

from facesynth.texture.consistency import colour_corrections

# Gains recovered within this (relative), however far out of register the photographs are.
GAIN_TOL = 0.02


def test_gains_survive_misregistration() -> None:
    """Three photographs of one textured strip, the second and third 5 and 9 points out of
    register and exposed 0.8x and (1.2, 1.0, 0.9)x: the corrections undo the exposure (a
    point-by-point fit would shrink the gains toward the mean instead)."""
    rng = np.random.default_rng(0)
    n = 4000
    base = np.clip(0.5 + 0.3 * np.sin(np.arange(n)[:, None] / 3.0 + np.array([0.0, 1.0, 2.0])), 0, 1)
    base = base + rng.normal(0.0, 0.05, base.shape)
    true_gain = np.array([[1.0, 1.0, 1.0], [0.8, 0.8, 0.8], [1.2, 1.0, 0.9]])
    colours = np.stack([np.roll(base, s, axis=0) * g for s, g in zip((0, 5, 9), true_gain, strict=True)])
    weights = np.ones((3, n))
    weights[0] *= 2.0  # the reference: the most weight
    corr = colour_corrections(["a", "b", "c"], weights, colours)
    for k, name in enumerate("abc"):
        gain, offset = corr[name]
        assert np.allclose(gain * true_gain[k], 1.0, rtol=GAIN_TOL), (name, gain)
        assert np.array_equal(offset, np.zeros(3))


def test_photographs_that_do_not_overlap_stay_as_they_are() -> None:
    colours = np.random.default_rng(1).random((2, 100, 3))
    weights = np.zeros((2, 100))
    weights[0, :50] = 1.0
    weights[1, 50:] = 1.0
    corr = colour_corrections(["a", "b"], weights, colours)
    assert all(np.array_equal(g, np.ones(3)) and np.array_equal(o, np.zeros(3)) for g, o in corr.values())
