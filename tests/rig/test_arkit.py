"""ARKit's names and their mapping to ICT-FaceKit's shapes."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.rig import (
    ARKIT_NAMES,
    ARKIT_ONLY,
    arkit_to_ict,
    arkit_weights_to_ict,
    ict_to_arkit,
    ict_weights_to_arkit,
)
from facesynth.template.shape_model import mode_fields


def test_52_names_and_every_ict_shape_has_one() -> None:
    assert len(ARKIT_NAMES) == len(set(ARKIT_NAMES)) == 52
    ict, _ = mode_fields("expression")
    assert len(ict) == 53
    driven = [s for a in ARKIT_NAMES for s in arkit_to_ict(a)]
    assert sorted(driven) == sorted(ict)  # each ICT shape driven by exactly one ARKit shape
    for name in ict:
        assert name in arkit_to_ict(ict_to_arkit(name))
    assert arkit_to_ict("browInnerUp") == ("browInnerUp_L", "browInnerUp_R")
    assert arkit_to_ict("eyeBlinkLeft") == ("eyeBlink_L",)
    assert arkit_to_ict("jawLeft") == ("jawLeft",)  # a direction, not a side
    assert arkit_to_ict("tongueOut") == ()
    assert ARKIT_ONLY == ("tongueOut",)


@given(st.lists(st.floats(0.0, 1.0), min_size=52, max_size=52))
def test_arkit_weights_survive_the_round_trip(values: list[float]) -> None:
    ict, _ = mode_fields("expression")
    arkit = dict(zip(ARKIT_NAMES, values, strict=True))
    there = arkit_weights_to_ict(arkit, ict)
    back = ict_weights_to_arkit({**there, "tongueOut": arkit["tongueOut"]})
    assert back == pytest.approx(arkit)


def test_split_shapes_average_and_unknown_names_are_refused() -> None:
    got = ict_weights_to_arkit({"cheekPuff_L": 1.0, "cheekPuff_R": 0.5})
    assert got["cheekPuff"] == pytest.approx(0.75)
    assert got["tongueOut"] == 0.0
    with pytest.raises(InputError, match="52 ARKit names"):
        arkit_to_ict("mouthSmile")
    with pytest.raises(InputError, match="no ARKit shape"):
        ict_to_arkit("PupilDilate_L")
