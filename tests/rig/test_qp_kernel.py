"""The tracker's compiled box-constrained quadratic programme against SciPy's bounded least
squares on the same problems."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from facesynth.rig._qp_kernel import solve_box_qp

# The two solvers' minimisers agree within this (their objectives within rounding).
AGREE = 1e-5


@given(st.integers(0, 2**31 - 1), st.integers(2, 12), st.integers(0, 4))
def test_it_finds_scipys_minimiser(seed: int, n_bounded: int, n_free: int) -> None:
    rng = np.random.default_rng(seed)
    n = n_bounded + n_free
    A = rng.normal(size=(3 * n, n))
    b = rng.normal(size=3 * n)
    lo = np.concatenate([np.full(n_free, -np.inf), np.zeros(n_bounded)])
    hi = np.concatenate([np.full(n_free, np.inf), np.ones(n_bounded)])
    want = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-12).x
    result = solve_box_qp(A.T @ A, A.T @ b, lo, hi, np.zeros(n))
    assert result.settled
    got = result.x
    np.testing.assert_allclose(got, want, atol=AGREE)
    assert np.all(got >= lo)
    assert np.all(got <= hi)
