"""The shape-check helper: the array back, or an InputError naming the argument and both shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.checks import as_array, shape_text
from facesynth.errors import CameraError, InputError


def test_the_message_names_the_argument_and_both_shapes() -> None:
    with pytest.raises(InputError, match=r"^vertices: expected shape \(V, 3\), got \(5, 2\)$"):
        as_array(np.zeros((5, 2)), "vertices", ("V", 3))
    with pytest.raises(InputError, match=r"^t: expected shape \(3,\), got \(\)$"):
        as_array(1.0, "t", (3,))


def test_a_good_argument_comes_back_as_an_array_of_the_dtype() -> None:
    out = as_array([[1, 2, 3]], "points", ("N", 3))
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [[1.0, 2.0, 3.0]])
    tris = as_array([[0, 1, 2]], "triangles", ("T", 3), dtype=np.int64)
    assert tris.dtype == np.int64
    assert as_array(np.zeros(3, np.uint8), "image", dtype=None).dtype == np.uint8


def test_a_name_used_twice_must_be_one_size() -> None:
    as_array(np.zeros((4, 4)), "m", ("N", "N"))
    with pytest.raises(InputError, match=r"^m: expected shape \(N, N\), got \(4, 3\)$"):
        as_array(np.zeros((4, 3)), "m", ("N", "N"))


def test_finite_copy_contiguous_and_error_type() -> None:
    with pytest.raises(InputError, match=r"^points: must be finite$"):
        as_array([[0.0, np.nan, 0.0]], "points", ("N", 3), finite=True)
    a = np.zeros((2, 3))
    assert as_array(a, "a") is a
    assert as_array(a, "a", copy=True) is not a
    assert as_array(a, "a", contiguous=True, copy=True) is not a
    assert as_array(a.T, "a", contiguous=True).flags.c_contiguous
    with pytest.raises(CameraError, match=r"^R: expected shape \(3, 3\), got \(2, 2\)$"):
        as_array(np.eye(2), "R", (3, 3), error=CameraError)


@given(
    st.lists(st.integers(0, 4), min_size=0, max_size=3),
    st.lists(st.one_of(st.integers(0, 4), st.sampled_from(["N", "M"])), min_size=0, max_size=3),
)
def test_the_check_agrees_with_matching_size_by_size(got: list[int], want: list[int | str]) -> None:
    named: dict[str, int] = {}
    fits = len(got) == len(want) and all(
        (named.setdefault(w, g) == g) if isinstance(w, str) else g == w
        for g, w in zip(got, want, strict=False)
    )
    value = np.zeros(tuple(got))
    if fits:
        assert as_array(value, "x", want).shape == tuple(got)
    else:
        with pytest.raises(InputError) as info:
            as_array(value, "x", want)
        assert str(info.value) == f"x: expected shape {shape_text(want)}, got {shape_text(tuple(got))}"


@given(st.lists(st.integers(0, 9), min_size=0, max_size=4))
def test_shape_text_prints_int_shapes_as_python_does(shape: list[int]) -> None:
    assert shape_text(tuple(shape)) == str(tuple(shape))
