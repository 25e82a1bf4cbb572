"""The compiled sweep is the numpy reference implementation of Appendix A, to round-off."""

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.pose import build_problem
from facesynth.pose.init import initial_state
from facesynth.pose.paper import solve_paper
from facesynth.synth import make_scene


@pytest.mark.parametrize("mode", ["per-camera", "shared", "fixed"])
def test_compiled_iteration_equals_numpy_stages(template, mode: str) -> None:
    scene = make_scene(9, landmarks="ibug68", sigma_px=0.5)
    problem = build_problem(scene.annotations, template.vertices, focal_mode=mode)  # type: ignore[arg-type]
    a = initial_state(problem, mode)  # type: ignore[arg-type]
    b = a.copy()
    kwargs = {"focal_mode": mode, "max_iterations": 25, "rtol": 0.0, "atol_px": 0.0, "acceleration": 0}
    reference = solve_paper(problem, a, compiled=False, **kwargs)  # type: ignore[arg-type]
    compiled = solve_paper(problem, b, compiled=True, **kwargs)  # type: ignore[arg-type]
    assert reference.iterations == compiled.iterations == 25
    np.testing.assert_allclose(compiled.rms_history, reference.rms_history, rtol=1e-9)
    np.testing.assert_allclose(b.R, a.R, atol=1e-10)
    np.testing.assert_allclose(b.points, a.points, atol=1e-8)
    np.testing.assert_allclose(b.focal, a.focal, rtol=1e-9)
    assert reference.rms_history[-1] < reference.rms_history[0]


def test_acceleration_reaches_the_same_fixed_point_faster(template) -> None:
    scene = make_scene(9, landmarks="dense112", sigma_px=0.5)
    problem = build_problem(scene.annotations, template.vertices)
    plain, fast = initial_state(problem, "per-camera"), initial_state(problem, "per-camera")
    info_plain = solve_paper(problem, plain, acceleration=0, rtol=1e-10, max_iterations=20000)
    info_fast = solve_paper(problem, fast, rtol=1e-10)
    assert info_plain.converged
    assert info_fast.converged
    assert info_fast.iterations < info_plain.iterations / 3
    assert info_fast.rms_history[-1] == pytest.approx(info_plain.rms_history[-1], rel=1e-5)
    # The accelerated loop never accepts a step worse than a plain sweep would give, so its
    # error decreases monotonically after the first sweep.
    assert np.all(np.diff(info_fast.rms_history[1:]) <= 1e-12)


def test_numpy_stages_refuse_acceleration(template) -> None:
    problem = build_problem(make_scene(1).annotations, template.vertices)
    with pytest.raises(InputError, match="acceleration=0"):
        solve_paper(problem, initial_state(problem, "per-camera"), compiled=False)
