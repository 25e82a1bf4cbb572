"""The person's rig: blends of its shapes and the eyes turned for the gaze shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.rig import EYE_LOOK_DEG, PersonalRig
from facesynth.template import Template


def test_no_weights_is_the_neutral_and_one_shape_is_that_shape(transferred: PersonalRig) -> None:
    np.testing.assert_array_equal(transferred.vertices({}), transferred.neutral)
    i = transferred.names.index("jawOpen")
    np.testing.assert_allclose(
        transferred.vertices({"jawOpen": 1.0}), transferred.neutral + transferred.deltas[i], atol=1e-12
    )


@given(st.sampled_from(["mouthSmile_L", "browDown_R", "jawOpen", "cheekPuff_L"]), st.floats(0.0, 1.0))
def test_a_blend_is_linear_in_a_shape_weight(transferred: PersonalRig, name: str, w: float) -> None:
    """Away from the gaze shapes the rig is the linear blend: half the weight, half the motion."""
    full = transferred.vertices({name: 1.0}) - transferred.neutral
    part = transferred.vertices({name: w}) - transferred.neutral
    np.testing.assert_allclose(part, w * full, atol=1e-9)


def test_looking_out_turns_the_eyeball_rigidly(transferred: PersonalRig, template: Template) -> None:
    """eyeLookOut_L turns the person's left eye (+x) toward their left by EYE_LOOK_DEG['Out'],
    about its centre, and leaves the right eye where it was."""
    left, right = transferred.eyes["eye_left"], transferred.eyes["eye_right"]
    assert transferred.neutral[left, 0].mean() > 0 > transferred.neutral[right, 0].mean()
    turned = transferred.vertices({"eyeLookOut_L": 1.0})
    n, t = transferred.neutral[left], turned[left]
    np.testing.assert_allclose(t.mean(axis=0), n.mean(axis=0), atol=1e-9)
    d_n = np.linalg.norm(n[:50, None] - n[None, :50], axis=2)
    d_t = np.linalg.norm(t[:50, None] - t[None, :50], axis=2)
    np.testing.assert_allclose(d_t, d_n, atol=1e-9)
    # The eye's front (its most forward point) moved toward +x by the angle.
    front = int(np.argmax(n[:, 2]))
    c = n.mean(axis=0)
    before, after = n[front] - c, t[front] - c
    angle = np.degrees(np.arctan2(after[0], after[2]) - np.arctan2(before[0], before[2]))
    assert angle == pytest.approx(EYE_LOOK_DEG["Out"], abs=0.5)
    np.testing.assert_array_equal(turned[right], transferred.blend({"eyeLookOut_L": 1.0})[right])


def test_bad_weights_are_named(transferred: PersonalRig) -> None:
    with pytest.raises(InputError, match="no shape 'smile'"):
        transferred.vertices({"smile": 1.0})
    with pytest.raises(InputError, match="expected finite"):
        transferred.vertices({"jawOpen": float("nan")})
    with pytest.raises(InputError, match=r"expected \(53,\)"):
        transferred.vertices(np.zeros(3))
    with pytest.raises(InputError, match="each shape once"):
        PersonalRig(("a", "a"), transferred.neutral, transferred.deltas[:2])


def test_texture_shares_follow_the_captured_expressions(transferred: PersonalRig) -> None:
    """At a captured expression's own weights its texture is shown whole; at none, the
    neutral's; half way, half of it; the shares always sum to 1."""
    rig = transferred
    assert rig.captured, "the fixture's rig knows its captured expressions' weights"
    name, own = next(iter(rig.captured.items()))
    shares = rig.texture_shares(own)
    assert shares[name] == pytest.approx(1.0, abs=1e-6)
    assert rig.texture_shares({}) == {"neutral": 1.0, **dict.fromkeys(rig.captured, 0.0)}
    half = rig.texture_shares({k: 0.5 * v for k, v in own.items()})
    assert half[name] == pytest.approx(0.5, abs=1e-6)
    assert half["neutral"] == pytest.approx(0.5, abs=1e-6)
    for w in (own, {}, {"jawOpen": 1.0, "mouthSmile_L": 1.0}):
        assert sum(rig.texture_shares(w).values()) == pytest.approx(1.0)
