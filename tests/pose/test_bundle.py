import numpy as np
import pytest

from facesynth.pose import build_problem, bundle_adjust
from facesynth.pose.bundle import _gauge_basis, _Model
from facesynth.pose.init import initial_state
from facesynth.synth import make_scene


@pytest.mark.parametrize("mode", ["per-camera", "shared", "fixed"])
def test_analytic_jacobian_matches_finite_differences(template, mode: str) -> None:
    scene = make_scene(3, landmarks="ibug68", sigma_px=0.5)
    problem = build_problem(scene.annotations, template.vertices, focal_mode=mode)  # type: ignore[arg-type]
    # Drop a few observations so some points are single-view and the prior rows take part.
    keep = np.ones(problem.n_obs, dtype=bool)
    for j in range(0, problem.n_points, 7):
        rows = np.nonzero(problem.obs_pt == j)[0]
        keep[rows[1:]] = False
    import dataclasses

    problem = dataclasses.replace(
        problem,
        obs_cam=problem.obs_cam[keep],
        obs_pt=problem.obs_pt[keep],
        obs_xy=problem.obs_xy[keep],
    )
    assert np.any(problem.views_per_point() == 1)
    start = initial_state(problem, mode)  # type: ignore[arg-type]
    model = _Model(problem, start, mode, 2.0, problem.initial_points)  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    x = model.x0(start)
    x[: model.K * model.per_cam].reshape(model.K, model.per_cam)[:, :3] += rng.normal(0, 0.05, (model.K, 3))
    J = model.jacobian(x).toarray()
    h = 1e-6
    numeric = np.empty_like(J)
    for j in range(model.n):
        step = h * max(1.0, abs(x[j]))
        e = np.zeros(model.n)
        e[j] = step
        numeric[:, j] = (model.residuals(x + e) - model.residuals(x - e)) / (2 * step)
    scale = np.maximum(np.abs(numeric).max(axis=0), 1e-12)
    assert np.max(np.abs(J - numeric) / scale) < 1e-5


def test_gauge_basis_spans_similarity_motions() -> None:
    pts = np.random.default_rng(1).normal(size=(20, 3))
    G = _gauge_basis(pts)
    np.testing.assert_allclose(G.T @ G, np.eye(7), atol=1e-12)
    motion = (0.01 * np.cross([0.3, -0.2, 0.5], pts - pts.mean(0)) + 0.02 * pts + [1.0, 2.0, 3.0]).ravel()
    np.testing.assert_allclose(G @ (G.T @ motion), motion, atol=1e-12)


def test_bundle_adjustment_never_worsens_the_start(template) -> None:
    scene = make_scene(8, landmarks="pose13", sigma_px=1.0)
    problem = build_problem(scene.annotations, template.vertices)
    start = initial_state(problem, "per-camera")
    before = np.sqrt(np.mean(np.sum(start.residuals(problem, problem.centred_xy()) ** 2, axis=1)))
    state, info = bundle_adjust(problem, start)
    after = np.sqrt(np.mean(np.sum(state.residuals(problem, problem.centred_xy()) ** 2, axis=1)))
    assert info.converged
    assert after < before
    assert after < 1.5
