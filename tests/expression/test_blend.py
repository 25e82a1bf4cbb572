import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.expression import (
    EXPRESSION_RECIPES,
    REGIONS,
    Brush,
    Expression,
    PaintCanvas,
    Subject,
    blend_vertices,
    global_weights,
    region_memberships,
    regional_weights,
    synthetic_subject,
    weight_column,
)

NAMES = list(EXPRESSION_RECIPES)


@pytest.fixture(scope="module")
def subject() -> Subject:
    return synthetic_subject(3)


def test_the_synthetic_subject_has_the_papers_eight_expressions(subject: Subject) -> None:
    assert subject.names == ["neutral", "happy", "amused", "angry", "surprised", "sad", "sleepy", "pained"]
    neutral = subject.expressions["neutral"].vertices
    for name in NAMES[1:]:
        assert np.abs(subject.expressions[name].vertices - neutral).max() > 0.2, name


@settings(max_examples=20)
@given(name=st.sampled_from(NAMES))
def test_one_expression_at_weight_one_is_that_expression_exactly(subject: Subject, name: str) -> None:
    out = blend_vertices(subject, global_weights(subject, {name: 1.0}))
    np.testing.assert_array_equal(out, subject.expressions[name].vertices)


def test_the_neutral_takes_the_remainder_and_extrapolation_works(subject: Subject) -> None:
    col = weight_column(subject, {"happy": 0.3, "sad": 0.2})
    assert col.sum() == pytest.approx(1.0)
    assert col[subject.index("neutral")] == pytest.approx(0.5)
    n, h = subject.expressions["neutral"].vertices, subject.expressions["happy"].vertices
    np.testing.assert_allclose(
        blend_vertices(subject, weight_column(subject, {"happy": 1.5})), n + 1.5 * (h - n)
    )
    with pytest.raises(InputError, match="no expression 'joyful'"):
        weight_column(subject, {"joyful": 1.0})


def test_worried_is_a_blend_of_surprised_and_sad(subject: Subject) -> None:
    # Figure 4 of the paper: "worried" = surprised + sad.
    worried = blend_vertices(subject, global_weights(subject, {"surprised": 0.5, "sad": 0.5}))
    mid = 0.5 * (subject.expressions["surprised"].vertices + subject.expressions["sad"].vertices)
    np.testing.assert_allclose(worried, mid, atol=1e-12)


@settings(max_examples=25)
@given(
    strokes=st.lists(
        st.tuples(
            st.integers(0, 6705),
            st.floats(0.5, 4.0),
            st.sampled_from(NAMES),
            st.floats(0.0, 1.0),
            st.sampled_from(["smooth", "linear", "constant"]),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_paint_strokes_keep_weights_summing_to_one_and_undo_is_exact(subject: Subject, strokes) -> None:
    canvas = PaintCanvas.start(subject)
    history = [canvas.weights.copy()]
    for vertex, radius, expr, opacity, falloff in strokes:
        centre = tuple(canvas.positions[vertex])
        canvas.stroke(Brush(centre, radius, expr, opacity, falloff))  # type: ignore[arg-type]
        np.testing.assert_allclose(canvas.weights.sum(axis=0), 1.0, atol=1e-12)
        assert canvas.weights.min() >= -1e-12
        history.append(canvas.weights.copy())
    for expected in reversed(history[:-1]):
        assert canvas.undo()
        assert np.array_equal(canvas.weights, expected)  # bit for bit
    assert not canvas.undo()
    for expected in history[1:]:
        assert canvas.redo()
        assert np.array_equal(canvas.weights, expected)
    assert not canvas.redo()


def test_a_stroke_paints_only_within_its_radius(subject: Subject) -> None:
    canvas = PaintCanvas.start(subject)
    centre = canvas.positions[4857]  # nose tip
    touched = canvas.stroke(Brush(tuple(centre), 2.0, "happy", 1.0, "constant"))
    d = np.linalg.norm(canvas.positions - centre, axis=1)
    assert touched == int((d < 2.0).sum())
    assert np.all(canvas.weights[subject.index("happy"), d < 2.0] == 1.0)
    assert np.all(canvas.weights[subject.index("happy"), d >= 2.0] == 0.0)
    with pytest.raises(InputError, match="radius"):
        Brush(tuple(centre), 0.0, "happy")
    with pytest.raises(InputError, match="opacity"):
        Brush(tuple(centre), 1.0, "happy", opacity=1.5)


def test_region_memberships_partition_the_face(template) -> None:
    m = region_memberships(template)
    assert m.shape == (6, template.n_vertices)
    np.testing.assert_allclose(m.sum(axis=0), 1.0, atol=1e-12)
    nose = 4857
    assert m[REGIONS.index("eyes_left"), 1401] < 0.5
    assert m[REGIONS.index("forehead_right"), 1401] > 0.5
    assert m[REGIONS.index("lower_face_left"), 6213] > 0.9  # the left mouth corner
    assert 0.4 < m[[2, 3], nose].sum() + m[[4, 5], nose].sum() <= 1.0 + 1e-12


@settings(max_examples=20)
@given(
    values=st.lists(st.floats(-0.5, 1.5), min_size=6, max_size=6),
    expr=st.sampled_from(NAMES[1:]),
    feather=st.floats(1.0, 4.0),
)
def test_a_regional_blend_has_no_seam(subject: Subject, template, values, expr, feather) -> None:
    sliders = {r: {expr: v} for r, v in zip(REGIONS, values, strict=True)}
    W = regional_weights(subject, template, sliders, feather=feather)
    np.testing.assert_allclose(W.sum(axis=0), 1.0, atol=1e-12)
    t = template.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    length = np.linalg.norm(template.vertices[edges[:, 0]] - template.vertices[edges[:, 1]], axis=1)
    jump = np.abs(W[:, edges[:, 0]] - W[:, edges[:, 1]]).max(axis=0)
    spread = max(values) - min(values)
    # The ramps' slope is at most 1.5 / feather per region boundary crossed (at most two at once).
    assert np.all(jump <= 3.0 * spread * length / feather + 1e-9)


def test_fake_smile_is_a_smiling_mouth_with_neutral_eyes(subject: Subject, template) -> None:
    # Figure 5 of the paper: the lower face of "happy" with the rest neutral.
    W = regional_weights(
        subject, template, {"lower_face_left": {"happy": 1.0}, "lower_face_right": {"happy": 1.0}}
    )
    out = blend_vertices(subject, W)
    happy, neutral = subject.expressions["happy"].vertices, subject.expressions["neutral"].vertices
    mouth = template.landmarks68[48]
    brow = template.landmarks68[19]
    np.testing.assert_allclose(out[mouth], happy[mouth], atol=1e-6)
    np.testing.assert_allclose(out[brow], neutral[brow], atol=1e-6)


def test_subject_validation(subject: Subject) -> None:
    e = subject.expressions["happy"]
    with pytest.raises(InputError, match="neutral 'neutral' is not among"):
        Subject("x", {"happy": e})
    short = Expression("short", e.vertices[:10])
    with pytest.raises(InputError, match="differ in vertex count"):
        Subject("x", {"neutral": subject.expressions["neutral"], "short": short})
    with pytest.raises(InputError, match=r"lacks the expression\(s\) \['joyful'\]"):
        subject.require(["happy", "joyful"])
    from facesynth.template import load_template

    with pytest.raises(InputError, match="unknown region"):
        regional_weights(subject, load_template(), {"chin": {"happy": 1.0}})
