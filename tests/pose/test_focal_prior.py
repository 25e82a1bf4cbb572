"""A focal-length prior (EXIF) in the bundle adjustment: it settles weakly determined focals."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.pose import recover_pose
from facesynth.synth import make_scene
from facesynth.template import Template

PRIOR_OFF = 1.05  # the prior is 5 % off the truth, as an EXIF value may be


def _focal_error(template: Template, seed: int, prior: bool) -> float:
    scene = make_scene(seed, n_cameras=3, landmarks="ibug68", sigma_px=1.5, azimuth_range=(-20, 20))
    truth = {n: c.f for n, c in scene.truth.cameras.items()}
    result = recover_pose(
        scene.annotations,
        template,
        focal_prior_px={n: PRIOR_OFF * f for n, f in truth.items()} if prior else None,
    )
    return float(np.max([abs(result.cameras[n].f / truth[n] - 1.0) for n in truth]))


def test_prior_bounds_the_focal_error(template: Template) -> None:
    # Seed 2: three views within 40 degrees, 1.5 px noise; the worst free focal length errs by
    # more than a third (measured), with the prior by under a fifth.
    free = _focal_error(template, 2, prior=False)
    held = _focal_error(template, 2, prior=True)
    assert free > 0.3
    assert held < 0.2
    assert held < 0.6 * free


def test_bad_prior(template: Template) -> None:
    scene = make_scene(0, n_cameras=3, landmarks="ibug68")
    bad = dict.fromkeys(scene.annotations.images, -1.0)
    with pytest.raises(InputError, match="focal_prior_px"):
        recover_pose(scene.annotations, template, focal_prior_px=bad)
