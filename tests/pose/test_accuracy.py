"""Accuracy with noisy marks over many random scenes (the issue's "Show" figures).

σ = 0.5 px on 1024² images, 5 cameras, 20 scenes; errors after similarity alignment of the
world. A maximum-likelihood bundle adjustment started at the truth reaches about 0.46° / 3.9 %
with 13 points and 0.10° / 0.74 % with 112, so the thresholds sit near what the noise allows.
"""

import numpy as np
import pytest

from tests.pose.helpers import compare, scene_for, solve

N_SCENES = 20
SIGMA_PX = 0.5
TARGETS = {  # points: (median rotation error deg, median relative focal error)
    "pose13": (0.6, 0.05),
    "dense112": (0.2, 0.015),
}
PAPER_RMS_RATIO = 1.2

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("points", ["pose13", "dense112"])
def test_median_errors_over_twenty_scenes(points: str) -> None:
    rot: dict[str, list[float]] = {"paper": [], "lm": []}
    foc: dict[str, list[float]] = {"paper": [], "lm": []}
    ratios = []
    for seed in range(N_SCENES):
        scene = scene_for("per-camera", 1000 + seed, landmarks=points, sigma_px=SIGMA_PX)
        rms = {}
        for method in ("paper", "lm"):
            result = solve(scene, method=method)
            assert result.ok, result.failure
            cmp = compare(result, scene)
            rot[method] += cmp.rotation_error_deg.values()
            foc[method] += cmp.focal_error.values()
            rms[method] = result.rms_px
        ratios.append(rms["paper"] / rms["lm"])
    max_rot, max_focal = TARGETS[points]
    assert np.median(rot["lm"]) <= max_rot
    assert np.median(foc["lm"]) <= max_focal
    assert np.median(rot["paper"]) <= max_rot
    assert np.median(foc["paper"]) <= max_focal
    assert max(ratios) <= PAPER_RMS_RATIO
    # The LM optimum is never worse than the paper's solution it starts from.
    assert min(ratios) >= 1.0 - 1e-9


# Median rotation error bounds (deg) for the sweep; per-camera focal lengths from few points in
# few views are the weakest setting.
SWEEP_ROTATION = {"per-camera": 1.5, "shared": 1.0, "fixed": 1.0}


@pytest.mark.parametrize("mode", ["per-camera", "shared", "fixed"])
@pytest.mark.parametrize("n_cameras", [3, 5, 8])
@pytest.mark.parametrize("points", ["pose13", "ibug68", "dense112"])
def test_option_sweep(mode: str, n_cameras: int, points: str) -> None:
    rot, foc = [], []
    for seed in range(4):
        scene = scene_for(
            mode,
            2000 + 10 * n_cameras + seed,
            n_cameras=n_cameras,
            landmarks=points,
            sigma_px=SIGMA_PX,
        )
        result = solve(scene, mode, method="lm")
        assert result.ok, result.failure
        assert result.rms_px < 2 * SIGMA_PX
        cmp = compare(result, scene)
        rot += cmp.rotation_error_deg.values()
        foc += cmp.focal_error.values()
    assert np.median(rot) < SWEEP_ROTATION[mode]
    if mode == "fixed":
        assert max(foc) < 1e-12
    else:
        assert np.median(foc) < 0.15


@pytest.mark.parametrize("mode", ["per-camera", "shared"])
def test_two_views_with_unknown_focal_lengths_are_flagged_or_bounded(mode: str) -> None:
    # Two cameras aimed at the same head: their optical axes meet, and two unknown focal lengths
    # are then not determined by the images (the classic self-calibration degeneracy); one shared
    # focal length is, more or less well. Either the result says so, or its error bars hold.
    flagged = 0
    for seed in range(6):
        scene = scene_for(mode, 3000 + seed, n_cameras=2, landmarks="dense112", sigma_px=SIGMA_PX)
        result = solve(scene, mode)
        if result.failure is not None:
            assert result.failure.reason == "ill_conditioned"
            assert "focal" in result.failure.message
            flagged += 1
        else:
            # When it is not flagged, the reported uncertainty must cover the actual error.
            cmp = compare(result, scene)
            for name, err in cmp.focal_error.items():
                assert err * result.cameras[name].f < 4 * result.focal_std_px[name]
    if mode == "per-camera":
        assert flagged >= 1


def test_two_views_with_known_focal_lengths_work() -> None:
    rot = []
    for seed in range(6):
        scene = scene_for("fixed", 3100 + seed, n_cameras=2, landmarks="ibug68", sigma_px=SIGMA_PX)
        result = solve(scene, "fixed")
        assert result.ok, result.failure
        rot += compare(result, scene).rotation_error_deg.values()
    assert np.median(rot) < 1.0


def test_focal_uncertainty_is_calibrated() -> None:
    z = []
    for seed in range(15):
        scene = scene_for("per-camera", 4000 + seed, landmarks="pose13", sigma_px=SIGMA_PX)
        result = solve(scene)
        cmp = compare(result, scene)
        for name, err in cmp.focal_error.items():
            z.append(err * result.cameras[name].f / result.focal_std_px[name])
    # |N(0, 1)| has median 0.67; the estimate uses the fit's RMS (slightly below σ), so allow slack.
    assert 0.4 < np.median(z) < 1.3
