"""similarity_align (Umeyama 1991): a known similarity is recovered; zero weights ignore points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.errors import DegenerateDataError, InputError
from facesynth.geometry import similarity_align
from facesynth.rotation import rodrigues

EXACT_TOL = 1e-9


@settings(max_examples=25, deadline=None)
@given(
    rvec=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
    t=st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3),
    scale=st.floats(0.2, 5.0),
)
def test_a_known_similarity_is_recovered(rvec: list[float], t: list[float], scale: float) -> None:
    src = np.random.default_rng(0).normal(size=(40, 3))
    R = rodrigues(np.array(rvec))
    dst = scale * src @ R.T + np.array(t)
    sim = similarity_align(src, dst)
    assert sim.scale == pytest.approx(scale, rel=1e-9)
    assert np.allclose(sim.R, R, atol=EXACT_TOL)
    assert np.allclose(sim.apply(src), dst, atol=1e-8)


def test_points_of_zero_weight_do_not_pull() -> None:
    rng = np.random.default_rng(1)
    src = rng.normal(size=(30, 3))
    R = rodrigues(np.array([0.1, -0.3, 0.2]))
    dst = 1.5 * src @ R.T + [1.0, 2.0, 3.0]
    dst[:5] += rng.normal(scale=5.0, size=(5, 3))  # outliers
    w = np.ones(30)
    w[:5] = 0.0
    sim = similarity_align(src, dst, weights=w)
    assert sim.scale == pytest.approx(1.5, rel=1e-9)
    assert np.allclose(sim.apply(src[5:]), dst[5:], atol=1e-8)
    # Equal weights are the unweighted fit.
    a, b = similarity_align(src, dst), similarity_align(src, dst, weights=np.full(30, 7.0))
    assert np.allclose(a.R, b.R)
    assert a.scale == pytest.approx(b.scale)
    assert np.allclose(a.t, b.t)
    rigid = similarity_align(src, dst, allow_scale=False)
    assert rigid.scale == 1.0


def test_misuse_is_named() -> None:
    src = np.random.default_rng(2).normal(size=(10, 3))
    with pytest.raises(InputError, match="weights"):
        similarity_align(src, src, weights=-np.ones(10))
    with pytest.raises(InputError, match="weights"):
        similarity_align(src, src, weights=np.zeros(10))
    with pytest.raises(InputError, match="weights"):
        similarity_align(src, src, weights=np.ones(3))
    with pytest.raises(DegenerateDataError, match="at least 3"):
        similarity_align(src[:2], src[:2])
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(DegenerateDataError, match="collinear"):
        similarity_align(line, line)
