"""Example-based correction: the person's captured expressions reshape the transferred rig."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.expression import EXPRESSION_RECIPES, Subject
from facesynth.rig import PersonalRig, build_rig, correct_rig, solve_weights
from facesynth.template import Template

# The synthetic person's expressions are the ICT model's linear compositions; the transferred
# rig makes them within a fraction of a millimetre, the corrected one closer each, and on
# average at least this much closer.
CORRECTED_SHARE = 0.5
# Their weights come back from the corrected rig within this (mean absolute over the recipe's
# shapes).
WEIGHT_TOL = 0.1


def test_the_captured_expressions_are_reproduced_closer(template: Template, person: Subject, face) -> None:
    built = build_rig(template, person)
    c = built.correction
    assert c is not None
    for name in c.error_before_mm:
        assert c.error_after_mm[name] < c.error_before_mm[name], name
    before, after = np.mean(list(c.error_before_mm.values())), np.mean(list(c.error_after_mm.values()))
    assert after < CORRECTED_SHARE * before
    for name, recipe in EXPRESSION_RECIPES.items():
        if not recipe:
            continue
        got = built.rig.captured[name]
        assert np.mean([abs(got.get(k, 0.0) - w) for k, w in recipe.items()]) < WEIGHT_TOL, name


def test_shapes_no_example_uses_stay_as_transferred(transferred: PersonalRig, person: Subject, face) -> None:
    examples = {k: e.vertices for k, e in person.expressions.items() if k != person.neutral}
    c = correct_rig(transferred, examples, face)
    used = set()
    for x in examples.values():
        w = solve_weights(transferred, x, face).weights
        used |= {n for n, v in w.items() if v > 0.0}
    for i, name in enumerate(transferred.names):
        if name not in used:
            np.testing.assert_allclose(c.rig.deltas[i], transferred.deltas[i], atol=1e-12, err_msg=name)
    # Nothing outside the measured face is reshaped ...
    outside = np.ones(transferred.n_vertices, bool)
    outside[face] = False
    np.testing.assert_array_equal(c.rig.deltas[:, outside], transferred.deltas[:, outside])
    # ... and the eyeballs never are, even when measured over them (they turn, they do not bend).
    eyes = np.concatenate(list(transferred.eyes.values()))
    with_eyes = correct_rig(transferred, examples, np.concatenate([face, eyes]))
    np.testing.assert_array_equal(with_eyes.rig.deltas[:, eyes], transferred.deltas[:, eyes])


def test_bad_input_is_named(transferred: PersonalRig, face) -> None:
    with pytest.raises(InputError, match="examples"):
        correct_rig(transferred, {}, face)
    with pytest.raises(InputError, match="rounds"):
        correct_rig(transferred, {"a": transferred.neutral}, face, rounds=0)
    with pytest.raises(InputError, match="ridge"):
        correct_rig(transferred, {"a": transferred.neutral}, face, ridge=0.0)
    with pytest.raises(InputError, match="vertices"):
        correct_rig(transferred, {"a": transferred.neutral}, [transferred.n_vertices])
    with pytest.raises(InputError, match="editable"):
        correct_rig(transferred, {"a": transferred.neutral}, face, editable=np.ones(3, bool))
