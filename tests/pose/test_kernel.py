"""The compiled sweep is the numpy reference implementation of Appendix A, to round-off."""

import numpy as np
import pytest

from facesynth.pose import _kernel, build_problem
from facesynth.pose.init import initial_state
from facesynth.pose.paper import solve_paper
from facesynth.synth import make_scene


@pytest.mark.parametrize("mode", ["per-camera", "shared", "fixed"])
def test_compiled_iteration_equals_numpy_stages(template, mode: str) -> None:
    scene = make_scene(9, landmarks="ibug68", sigma_px=0.5)
    problem = build_problem(scene.annotations, template.vertices, focal_mode=mode)  # type: ignore[arg-type]
    a = initial_state(problem, mode)  # type: ignore[arg-type]
    b = a.copy()
    info = solve_paper(problem, a, focal_mode=mode, max_iterations=25, rtol=0.0, atol_px=0.0)  # type: ignore[arg-type]
    xy = problem.centred_xy()
    focal = b.focal.copy()
    if mode == "shared":
        focal[:] = np.exp(np.mean(np.log(focal)))
        b.s = focal * b.eta
    history = np.zeros(26)
    it, _status, _ = _kernel.paper_loop(
        b.R, b.tx, b.ty, b.eta, b.s, b.points, focal, problem.obs_cam, problem.obs_pt,
        np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
        _kernel.MODE_CODES[mode], 1e-6, 25, 0.0, 0.0, 0, history,
    )  # fmt: skip
    assert it == info.iterations == 25
    np.testing.assert_allclose(history[: it + 1], info.rms_history, rtol=1e-9)
    np.testing.assert_allclose(b.R, a.R, atol=1e-10)
    np.testing.assert_allclose(b.points, a.points, atol=1e-8)
    np.testing.assert_allclose(b.focal, a.focal, rtol=1e-9)
    assert info.rms_history[-1] < info.rms_history[0]
