"""A Live Link Face take as a timeline: its samples' ARKit weights and head rotation come back
at their times."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.animation import take_timeline
from facesynth.errors import InputError
from facesynth.rig import ARKIT_NAMES, Take


def _take(n: int = 12) -> Take:
    rng = np.random.default_rng(0)
    weights = np.zeros((n, 52))
    weights[:, ARKIT_NAMES.index("jawOpen")] = np.linspace(0.0, 1.0, n)
    weights[:, ARKIT_NAMES.index("mouthSmileRight")] = rng.uniform(0.0, 1.0, n)
    rotations = np.zeros((n, 9))
    rotations[:, 0] = np.radians(np.linspace(-20.0, 20.0, n))  # yaw
    rotations[:, 1] = np.radians(5.0)  # pitch
    return Take(times_s=3.0 + np.arange(n) / 30.0, weights=weights, rotations=rotations, fps=60.0)


def test_the_timeline_plays_the_takes_samples() -> None:
    take = _take()
    tl = take_timeline(take)
    assert tl.fps == pytest.approx(30.0)
    assert tl.duration == pytest.approx(11 / 30.0)
    for k in (0, 5, 11):
        state = tl.sample(k / 30.0)
        got = np.array([state.rig_weights.get(n, 0.0) for n in ARKIT_NAMES])
        np.testing.assert_allclose(got, take.weights[k], atol=1e-4)  # idle weights left out
        np.testing.assert_allclose(state.rotation_deg, np.degrees(take.rotations[k, :3]), atol=1e-9)
    # Between two samples, halfway.
    jaw = take.weights[:, ARKIT_NAMES.index("jawOpen")]
    assert tl.sample(5.5 / 30.0).rig_weights["jawOpen"] == pytest.approx(0.5 * (jaw[5] + jaw[6]))
    assert len(tl.frame_times()) == 12


def test_a_single_sample_is_refused() -> None:
    take = _take(1)
    with pytest.raises(InputError, match="two samples"):
        take_timeline(take)
