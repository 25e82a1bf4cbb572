"""The ICT shape model's composition gives, bit for bit, what the synthetic scenes, the synthetic
subject and the shape prior computed before it had one home."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.expression.synthetic import EXPRESSION_RECIPES
from facesynth.synth import MILD_EXPRESSIONS, make_subject
from facesynth.template import Template, ict_shape_names, load_ict_shape
from facesynth.template.shape_model import add_modes, compose_shape, mode_fields, random_identity


def old_subject(seed: int, template: Template, expression: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """``synth.scene.make_subject`` as it was written out before the shape model."""
    coeffs = np.random.default_rng(seed).normal(0.0, 1.0, size=10)
    verts = template.vertices.copy()
    for j, cj in enumerate(coeffs):
        verts += cj * (load_ict_shape(f"identity{j:03d}") - template.vertices)
    for name, weight in expression.items():
        verts += weight * (load_ict_shape(name) - template.vertices)
    return verts, coeffs


@pytest.mark.parametrize("seed", [0, 1, 7])
@pytest.mark.parametrize("expression", [{}, MILD_EXPRESSIONS["smile"], MILD_EXPRESSIONS["jaw_drop"]])
def test_compose_shape_is_the_old_subject_formula(template, seed, expression) -> None:
    want, want_coeffs = old_subject(seed, template, expression)
    coeffs = random_identity(np.random.default_rng(seed))
    assert np.array_equal(coeffs, want_coeffs)
    assert np.array_equal(compose_shape(template, coeffs, expression), want)
    verts, got_coeffs = make_subject(np.random.default_rng(seed), template, expression=expression)
    assert np.array_equal(verts, want)
    assert np.array_equal(got_coeffs, want_coeffs)


def test_synthetic_subject_is_unchanged(template) -> None:
    subject = synthetic_subject(3, template=template)
    identity, _ = old_subject(3, template, {})
    for name, recipe in EXPRESSION_RECIPES.items():
        v = identity.copy()
        for shape, weight in recipe.items():
            v += weight * (load_ict_shape(shape) - template.vertices)
        assert np.array_equal(subject.expressions[name].vertices, v), name


def test_compose_shape_from_a_base_adds_only_the_expression(template) -> None:
    base = compose_shape(template, [0.5, -1.0])
    expr = {"jawOpen": 0.3}
    assert np.array_equal(
        compose_shape(template, [0.5, -1.0], expr), compose_shape(template, expression=expr, base=base)
    )
    assert np.array_equal(compose_shape(template), template.vertices)
    with pytest.raises(InputError, match="base"):
        compose_shape(template, base=np.zeros((3, 3)))


def test_mode_fields_and_add_modes_are_the_old_prior_composition(template) -> None:
    names, fields = mode_fields("identity")
    assert names == tuple(ict_shape_names()["identity"])
    assert not fields.flags.writeable
    assert np.array_equal(fields[2], load_ict_shape(names[2]) - template.vertices)
    coeffs = np.random.default_rng(5).normal(size=len(names))
    assert np.array_equal(
        add_modes(template.vertices, coeffs, fields), template.vertices + np.tensordot(coeffs, fields, axes=1)
    )
    with pytest.raises(InputError, match="kind"):
        mode_fields("pose")
