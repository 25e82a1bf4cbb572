"""Noise-free round trips: synthesize -> solve -> compare with the truth, and re-project."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.pose.helpers import compare, max_reprojection_of_truth, scene_for, solve

EXACT_RMS_PX = 1e-6
EXACT_ROTATION_DEG = 1e-4
EXACT_FOCAL = 1e-6


@pytest.mark.parametrize("method", ["paper", "lm"])
@pytest.mark.parametrize("mode", ["per-camera", "shared", "fixed"])
@pytest.mark.parametrize("points", ["pose13", "ibug68", "dense112"])
def test_noise_free_scenes_are_recovered_exactly(method: str, mode: str, points: str) -> None:
    scene = scene_for(mode, 21, landmarks=points, sigma_px=0.0)
    result = solve(scene, mode, method=method)
    assert result.ok, result.failure
    assert result.rms_px < EXACT_RMS_PX
    cmp = compare(result, scene)
    assert max(cmp.rotation_error_deg.values()) < EXACT_ROTATION_DEG
    assert max(cmp.focal_error.values()) < EXACT_FOCAL
    assert max_reprojection_of_truth(result, scene, cmp) < 1e-5
    if method == "paper":
        assert result.paper_converged
        assert result.bundle is None
    else:
        assert result.bundle is not None
        assert result.bundle.converged


@pytest.mark.parametrize("n_cameras", [3, 4, 6, 8])
@pytest.mark.parametrize("method", ["paper", "lm"])
def test_noise_free_recovery_for_other_view_counts(n_cameras: int, method: str) -> None:
    scene = scene_for("per-camera", 30 + n_cameras, n_cameras=n_cameras, landmarks="ibug68", sigma_px=0.0)
    result = solve(scene, method=method)
    assert result.ok, result.failure
    assert result.rms_px < EXACT_RMS_PX
    assert max(compare(result, scene).rotation_error_deg.values()) < EXACT_ROTATION_DEG


def test_the_result_is_in_the_template_frame(template) -> None:
    scene = scene_for("per-camera", 5, landmarks="dense112", sigma_px=0.5)
    result = solve(scene)
    ids = np.array(result.multi_view_points())
    recovered = np.array([result.points[v] for v in ids])
    # The subject differs from the template by its identity (< ~1 cm), not by a pose or scale.
    assert np.sqrt(np.mean(np.sum((recovered - template.vertices[ids]) ** 2, axis=1))) < 1.5
    assert np.linalg.norm(recovered.mean(axis=0) - template.vertices[ids].mean(axis=0)) < 0.5


def test_iterations_and_history_are_reported() -> None:
    scene = scene_for("per-camera", 6, sigma_px=0.5)
    plain = solve(scene, method="paper", acceleration=0)
    fast = solve(scene, method="paper")
    assert plain.paper_iterations > fast.paper_iterations > 1
    assert fast.iterations == fast.paper_iterations
    assert plain.rms_px == pytest.approx(fast.rms_px, rel=1e-3)
    capped = solve(scene, method="paper", max_iterations=3)
    assert capped.paper_iterations == 3
    assert not capped.paper_converged


def test_a_subject_with_an_expression_is_recovered_exactly() -> None:
    scene = scene_for("per-camera", 44, landmarks="ibug68", sigma_px=0.0, expression=("jawOpen", 0.6))
    result = solve(scene)
    assert result.ok, result.failure
    assert result.rms_px < EXACT_RMS_PX
    assert max(compare(result, scene).focal_error.values()) < EXACT_FOCAL


@settings(max_examples=12, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    n_cameras=st.integers(4, 8),
    points=st.sampled_from(["pose13", "ibug68", "dense112"]),
    mode=st.sampled_from(["per-camera", "fixed"]),
)
def test_property_exact_marks_are_explained_exactly(
    seed: int, n_cameras: int, points: str, mode: str
) -> None:
    scene = scene_for(mode, seed, n_cameras=n_cameras, landmarks=points, sigma_px=0.0)
    result = solve(scene, mode)
    assert result.ok, result.failure
    assert result.rms_px < EXACT_RMS_PX
    cmp = compare(result, scene)
    assert max(cmp.rotation_error_deg.values()) < EXACT_ROTATION_DEG
    assert max_reprojection_of_truth(result, scene, cmp) < 1e-5
