import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from facesynth.rotation import (
    rodrigues,
    rotation_angle_deg,
    rotation_log,
    skew,
    so3_left_jacobian,
    view_direction,
    view_rotation,
)

vectors = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3).map(np.array)
TOL = 1e-12


@given(vectors, vectors)
def test_skew_is_cross_product(v: np.ndarray, u: np.ndarray) -> None:
    np.testing.assert_allclose(skew(v) @ u, np.cross(v, u), atol=TOL)


@given(vectors)
def test_rodrigues_matches_scipy_and_log_inverts_it(v: np.ndarray) -> None:
    R = rodrigues(v)
    np.testing.assert_allclose(R, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    if np.linalg.norm(v) < np.pi - 1e-6:
        np.testing.assert_allclose(rotation_log(R), v, atol=1e-9)


def test_rodrigues_small_angles_are_accurate() -> None:
    v = np.array([1e-9, -2e-9, 3e-9])
    np.testing.assert_allclose(rodrigues(v), np.eye(3) + skew(v), atol=1e-17)


@given(vectors, vectors)
def test_left_jacobian_is_the_derivative_of_the_rotated_point(v: np.ndarray, u: np.ndarray) -> None:
    analytic = -skew(rodrigues(v) @ u) @ so3_left_jacobian(v)
    h = 1e-6
    numeric = np.stack(
        [(rodrigues(v + h * e) @ u - rodrigues(v - h * e) @ u) / (2 * h) for e in np.eye(3)], axis=1
    )
    np.testing.assert_allclose(analytic, numeric, atol=1e-7)


def test_view_rotation_conventions() -> None:
    # Frontal: the camera looks down -z, image x is the subject's left (+x), image y down.
    R = view_rotation(0.0, 0.0)
    np.testing.assert_allclose(R, np.diag([1.0, -1.0, -1.0]), atol=TOL)
    # Positive azimuth: the camera stands on the subject's left (+x) and looks back at it.
    R = view_rotation(90.0, 0.0)
    np.testing.assert_allclose(R[2], [-1.0, 0.0, 0.0], atol=TOL)
    # Positive elevation: the camera is above and looks down.
    R = view_rotation(0.0, 30.0)
    assert R[2, 1] < 0
    np.testing.assert_allclose(view_direction(0.0, 30.0), -R[2], atol=TOL)


@pytest.mark.parametrize("roll", [-5.0, 0.0, 12.0])
def test_view_rotation_is_a_rotation_with_the_requested_roll(roll: float) -> None:
    R = view_rotation(20.0, -10.0, roll)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=TOL)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert rotation_angle_deg(R, view_rotation(20.0, -10.0)) == pytest.approx(abs(roll))
