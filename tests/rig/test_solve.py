"""A shape's rig weights by bounded least squares."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.rig import PersonalRig, solve_weights

# Weights of an exact blend come back within this ...
EXACT_TOL = 0.02
# ... and, with 0.2 mm of noise on every vertex, their mean absolute error over the active
# shapes within the 0.1.
NOISY_MEAN_TOL = 0.1
NOISE_CM = 0.02
SHAPES = ["jawOpen", "mouthSmile_L", "mouthSmile_R", "browDown_L", "eyeBlink_R", "mouthPucker"]


@given(
    st.lists(
        st.sampled_from(
            ["jawOpen", "mouthSmile_L", "mouthSmile_R", "browDown_L", "eyeBlink_R", "mouthPucker"]
        ),
        min_size=1,
        max_size=4,
        unique=True,
    ),
    st.lists(st.floats(0.1, 1.0), min_size=4, max_size=4),
)
def test_the_weights_of_a_blend_come_back(transferred: PersonalRig, face, names, values) -> None:
    truth = dict(zip(names, values, strict=False))
    fit = solve_weights(transferred, transferred.blend(truth), face)
    got = fit.vector(transferred)
    want = transferred.weight_vector(truth)
    assert np.abs(got - want).max() < EXACT_TOL
    assert fit.rms_cm < 0.01


def test_noise_costs_little(transferred: PersonalRig, face) -> None:
    rng = np.random.default_rng(1)
    truth = {
        "jawOpen": 0.4,
        "mouthSmile_L": 0.7,
        "mouthSmile_R": 0.6,
        "browInnerUp_L": 0.5,
        "eyeBlink_L": 0.3,
    }
    target = transferred.blend(truth) + rng.normal(0.0, NOISE_CM, transferred.neutral.shape)
    got = solve_weights(transferred, target, face).weights
    assert np.mean([abs(got[k] - v) for k, v in truth.items()]) < NOISY_MEAN_TOL
    assert all(0.0 <= w <= 1.0 for w in got.values())


def test_only_the_shapes_asked_for_are_used(transferred: PersonalRig, face) -> None:
    target = transferred.blend({"jawOpen": 0.5, "mouthSmile_L": 0.5})
    got = solve_weights(transferred, target, face, shapes=("jawOpen",)).weights
    assert got["mouthSmile_L"] == 0.0
    assert got["jawOpen"] > 0.3


def test_bad_input_is_named(transferred: PersonalRig, face) -> None:
    with pytest.raises(InputError, match="target"):
        solve_weights(transferred, np.zeros((4, 3)), face)
    with pytest.raises(InputError, match="vertices"):
        solve_weights(transferred, transferred.neutral, [])
    with pytest.raises(InputError, match="no shape 'nope'"):
        solve_weights(transferred, transferred.neutral, face, shapes=("nope",))
    with pytest.raises(InputError, match="ridge"):
        solve_weights(transferred, transferred.neutral, face, ridge=-1.0)
