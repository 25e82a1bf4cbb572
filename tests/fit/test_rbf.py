import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit import KERNELS, fit_rbf, merge_coincident
from facesynth.fit.rbf import PAPER_KERNEL_SCALE_CM

KERNEL_NAMES = sorted(KERNELS)
REPRODUCE_TOL = 1e-8  # cm: interpolation at the centres
AFFINE_TOL = 1e-8


def face_points(template, n: int, seed: int) -> np.ndarray:
    ids = np.random.default_rng(seed).choice(6706, n, replace=False)
    return template.vertices[ids]


def test_paper_kernel_is_exp_of_minus_r_over_64_inches() -> None:
    assert pytest.approx(162.56) == PAPER_KERNEL_SCALE_CM
    r = np.array([0.0, 10.0, 162.56])
    np.testing.assert_allclose(
        KERNELS["paper"](r, PAPER_KERNEL_SCALE_CM), [1.0, np.exp(-10 / 162.56), np.exp(-1)]
    )


@settings(max_examples=25)
@given(seed=st.integers(0, 10_000), n=st.integers(5, 120), kernel=st.sampled_from(KERNEL_NAMES))
def test_the_interpolant_reproduces_its_centres(template, seed: int, n: int, kernel: str) -> None:
    p = face_points(template, n, seed)
    u = np.random.default_rng(seed + 1).normal(0.0, 0.5, (n, 3))
    f = fit_rbf(p, u, kernel=kernel)  # type: ignore[arg-type]
    np.testing.assert_allclose(f(p), u, atol=REPRODUCE_TOL)


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
def test_three_hundred_centres_are_solved_accurately(template, kernel: str) -> None:
    p = face_points(template, 300, 7)
    u = np.random.default_rng(8).normal(0.0, 0.5, (300, 3))
    f = fit_rbf(p, u, kernel=kernel)  # type: ignore[arg-type]
    np.testing.assert_allclose(f(p), u, atol=1e-6)
    assert np.all(np.isfinite(f(template.vertices)))


@settings(max_examples=25)
@given(
    seed=st.integers(0, 10_000),
    kernel=st.sampled_from(KERNEL_NAMES),
    A=st.lists(st.floats(-0.3, 0.3), min_size=9, max_size=9),
    b=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
)
def test_an_affine_displacement_is_reproduced_everywhere(template, seed, kernel, A, b) -> None:
    M, t = np.array(A).reshape(3, 3), np.array(b)
    p = face_points(template, 40, seed)
    f = fit_rbf(p, p @ M.T + t, kernel=kernel)
    x = template.vertices[::50]
    np.testing.assert_allclose(f(x), x @ M.T + t, atol=AFFINE_TOL)
    np.testing.assert_allclose(f.coefficients, 0.0, atol=1e-8)


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
def test_zero_displacements_give_zero(template, kernel: str) -> None:
    p = face_points(template, 30, 3)
    f = fit_rbf(p, np.zeros((30, 3)), kernel=kernel)  # type: ignore[arg-type]
    assert np.abs(f(template.vertices)).max() == 0.0


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000), kernel=st.sampled_from(KERNEL_NAMES))
def test_merged_duplicates_change_nothing(template, seed: int, kernel: str) -> None:
    p = face_points(template, 30, seed)
    u = np.random.default_rng(seed).normal(0.0, 0.5, (30, 3))
    dup = np.concatenate([p, p[:5]])
    f1 = fit_rbf(p, u, kernel=kernel)  # type: ignore[arg-type]
    f2 = fit_rbf(dup, np.concatenate([u, u[:5]]), kernel=kernel)  # type: ignore[arg-type]
    assert f2.merged == 5
    x = template.vertices[::97]
    np.testing.assert_allclose(f2(x), f1(x), atol=1e-9)


def test_merging_averages_conflicting_values() -> None:
    p = np.array([[0.0, 0, 0], [0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 1e-9], [2.0, 0, 0]])
    u = np.array([[1.0], [3.0], [5.0], [7.0], [9.0]])
    c, v, removed = merge_coincident(p, u)
    assert removed == 2
    np.testing.assert_allclose(v.ravel(), [2.0, 6.0, 9.0])
    assert len(c) == 3


def test_smoothing_trades_fidelity_for_smoothness(template) -> None:
    p = face_points(template, 60, 4)
    rng = np.random.default_rng(5)
    smooth = 0.1 * p
    noisy = smooth + rng.normal(0, 0.2, p.shape)
    exact = fit_rbf(p, noisy, kernel="thin_plate")
    smoothed = fit_rbf(p, noisy, kernel="thin_plate", smoothing=10.0)
    np.testing.assert_allclose(exact(p), noisy, atol=1e-8)
    x = template.vertices[:6706:20]
    err_exact = np.abs(exact(x) - 0.1 * x).mean()
    err_smooth = np.abs(smoothed(x) - 0.1 * x).mean()
    assert err_smooth < err_exact


def test_bad_input(template) -> None:
    p = face_points(template, 10, 0)
    with pytest.raises(InputError, match="kernel"):
        fit_rbf(p, p, kernel="sinc")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="smoothing"):
        fit_rbf(p, p, smoothing=-1.0)
    with pytest.raises(InputError, match="finite"):
        fit_rbf(p, np.full_like(p, np.nan))
    with pytest.raises(InputError, match=r"\(n, 3\)"):
        fit_rbf(p[:, :2], p)
    with pytest.raises(DegenerateDataError, match="at least 4 distinct"):
        fit_rbf(np.repeat(p[:1], 6, axis=0), np.zeros((6, 3)))
    flat = p.copy()
    flat[:, 2] = 1.0
    with pytest.raises(DegenerateDataError, match="coplanar"):
        fit_rbf(flat, np.zeros_like(flat))
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        fit_rbf(p, p)(np.zeros((3, 2)))


# Cholesky and the eigen-solution of the reduced system agree to this (cm) where both apply.
SOLVER_AGREEMENT_TOL = 1e-7


@pytest.fixture
def cholesky_calls(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Whether each reduced system was solved by Cholesky (True) or left to the eigen-solution."""
    from facesynth.fit import rbf as rbf_module

    calls: list[bool] = []
    real = rbf_module._definite_solve

    def counted(M: np.ndarray, b: np.ndarray) -> object:
        out = real(M, b)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(rbf_module, "_definite_solve", counted)
    return calls


@pytest.mark.parametrize("kernel", KERNEL_NAMES)
@pytest.mark.parametrize("smoothing", [0.0, 0.01])
def test_the_fast_solve_is_the_eigen_solution(
    template, kernel: str, smoothing: float, cholesky_calls: list[bool], monkeypatch: pytest.MonkeyPatch
) -> None:
    from facesynth.fit import rbf as rbf_module

    p = face_points(template, 600, 3)
    u = np.random.default_rng(4).normal(0.0, 0.5, (600, 3))
    fast = fit_rbf(p, u, kernel=kernel, smoothing=smoothing)  # type: ignore[arg-type]
    monkeypatch.setattr(rbf_module, "_definite_solve", lambda M, b: None)
    eigen = fit_rbf(p, u, kernel=kernel, smoothing=smoothing)  # type: ignore[arg-type]
    q = template.vertices[::50]
    np.testing.assert_allclose(fast(q), eigen(q), atol=SOLVER_AGREEMENT_TOL)
    if kernel in ("paper", "gaussian", "linear"):
        assert cholesky_calls == [True]  # definite (positive, or negative for r): Cholesky solved it


def test_a_nearly_singular_system_falls_back_to_the_eigen_solution(
    template, cholesky_calls: list[bool]
) -> None:
    # A Gaussian ten times wider than the face: its eigenvalues fall off past 1e-13 of the
    # largest, Cholesky declines, and the eigen-solution's cut gives a finite interpolant.
    from facesynth.fit import rbf as rbf_module

    p = face_points(template, 300, 9)
    u = np.random.default_rng(10).normal(0.0, 0.5, (300, 3))
    f = fit_rbf(p, u, kernel="gaussian", scale=200.0)
    assert cholesky_calls == [False]
    assert f.condition <= 1.0 / rbf_module.EIGEN_CUTOFF
    assert np.all(np.isfinite(f(template.vertices[::50])))
