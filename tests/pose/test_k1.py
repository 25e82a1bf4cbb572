"""Estimating the lenses' radial distortion (k1) in the bundle adjustment."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from facesynth.annotations import Annotations
from facesynth.pose import recover_pose
from facesynth.synth import make_scene
from facesynth.template import Template

K1 = -0.15  # a wide-angle lens's barrel distortion
K1_TOL = 0.03


def _distorted(seed: int) -> tuple[Annotations, dict[str, float]]:
    scene = make_scene(seed, n_cameras=5, landmarks="dense112", sigma_px=0.5)
    a = scene.annotations
    focal = {n: c.f for n, c in scene.truth.cameras.items()}
    points = []
    for p in a.points:
        at = {}
        for v, xy in p.at.items():
            info = a.images[v]
            c = np.array([(info.width - 1) / 2, (info.height - 1) / 2])
            q = xy - c
            at[v] = c + q * (1 + K1 * float(q @ q) / focal[v] ** 2)
        points.append(dataclasses.replace(p, at=at))
    return dataclasses.replace(a, points=tuple(points)), focal


@pytest.mark.parametrize("seed", [0, 3])
def test_k1_is_recovered_and_removes_the_distortion_residual(template: Template, seed: int) -> None:
    ann, focal = _distorted(seed)
    plain = recover_pose(ann, template)
    with_k1 = recover_pose(ann, template, estimate_k1=True)
    assert with_k1.ok
    assert with_k1.k1 == pytest.approx(K1, abs=K1_TOL)
    assert with_k1.rms_px < 0.7 < plain.rms_px  # back to the marks' own 0.5 px noise
    assert with_k1.to_camera_set().extra["k1"] == with_k1.k1
    err = max(abs(with_k1.cameras[n].f / focal[n] - 1) for n in focal)
    assert err < 0.02


def test_without_distortion_k1_stays_near_zero(template: Template) -> None:
    scene = make_scene(1, n_cameras=5, landmarks="dense112", sigma_px=0.5)
    result = recover_pose(scene.annotations, template, estimate_k1=True)
    assert abs(result.k1) < K1_TOL
