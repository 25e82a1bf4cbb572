"""The tracker's compiled box-constrained quadratic programme against SciPy's bounded least
squares on the same problems."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from facesynth.rig._qp_kernel import box_qp, box_qp_active, solve_box_qp

# The solvers' minimisers agree within this (their objectives within rounding).
AGREE = 1e-5


def _problem(seed: int, n_bounded: int, n_free: int, rows: int = 3) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    n = n_bounded + n_free
    A = rng.normal(size=(rows * n, n))
    b = rng.normal(size=rows * n) * 2.0
    lo = np.concatenate([np.full(n_free, -np.inf), np.zeros(n_bounded)])
    hi = np.concatenate([np.full(n_free, np.inf), np.ones(n_bounded)])
    return A, b, lo, hi


@given(st.integers(0, 2**31 - 1), st.integers(2, 59), st.integers(0, 6), st.booleans())
def test_it_finds_scipys_minimiser(seed: int, n_bounded: int, n_free: int, warm: bool) -> None:
    A, b, lo, hi = _problem(seed, n_bounded, n_free)
    want = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-12).x
    start = np.random.default_rng(seed + 1).uniform(-0.5, 1.5, len(lo)) if warm else np.zeros(len(lo))
    result = solve_box_qp(A.T @ A, A.T @ b, lo, hi, start)
    assert result.settled
    got = result.x
    np.testing.assert_allclose(got, want, atol=AGREE)
    assert np.all(got >= lo)
    assert np.all(got <= hi)


@given(st.integers(0, 2**31 - 1), st.integers(2, 12))
def test_coordinate_descent_the_fallback_finds_it_too(seed: int, n_bounded: int) -> None:
    A, b, lo, hi = _problem(seed, n_bounded, 2)
    want = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-12).x
    x = np.zeros(len(lo))
    sweeps = box_qp(A.T @ A, A.T @ b, lo, hi, x, 5000, 1e-11)
    assert sweeps < 5000
    np.testing.assert_allclose(x, want, atol=AGREE)


def test_equal_bounds_hold_a_variable_and_a_singular_block_falls_back() -> None:
    A, b, lo, hi = _problem(3, 8, 2)
    lo[5] = hi[5] = 0.0  # held at zero, as the tracker holds the weights while calibrating
    want = lsq_linear(
        A[:, np.arange(10) != 5], b, bounds=(np.delete(lo, 5), np.delete(hi, 5)), method="bvls"
    ).x
    got = solve_box_qp(A.T @ A, A.T @ b, lo, hi, np.full(10, 0.5)).x
    assert got[5] == 0.0
    np.testing.assert_allclose(np.delete(got, 5), want, atol=AGREE)
    # Two identical unbounded columns: G is singular on every free block, the Cholesky fails
    # and coordinate descent finds a minimiser (one of many): the least objective, in the box.
    A, b, lo, hi = _problem(3, 8, 2)
    A2 = np.hstack([A, A[:, :1]])
    lo2, hi2 = np.append(lo, -np.inf), np.append(hi, np.inf)
    with pytest.raises(np.linalg.LinAlgError):
        box_qp_active(A2.T @ A2, A2.T @ b, lo2, hi2, np.zeros(11), 64, 1e-9)
    G, h = A2.T @ A2, A2.T @ b
    result = solve_box_qp(G, h, lo2, hi2, np.zeros(11))
    best = lsq_linear(A2, b, bounds=(lo2, hi2), method="bvls", tol=1e-12).x

    def objective(x: np.ndarray) -> float:
        return float(0.5 * x @ G @ x - h @ x)

    assert objective(result.x) <= objective(best) + 1e-6
    assert np.all(result.x >= lo2)
    assert np.all(result.x <= hi2)
