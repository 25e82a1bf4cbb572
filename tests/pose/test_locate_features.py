"""A new photograph's camera refined by feature matches with the model's photographs."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.images import Photo
from facesynth.pose.locate import locate_by_features
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.synth.scan import load_lps_head
from tests.pose.helpers import render_lps

pytestmark = pytest.mark.slow

SIZE = 384
# Placed by features against the true surface: this near the truth.
MAX_ROTATION_ERR_DEG = 0.3


def _render(az: float, el: float) -> Photo:
    return render_lps(az, el, SIZE)[0]


def test_a_landmark_camera_a_little_off_is_put_right() -> None:
    mesh, _ = load_lps_head()
    photos = [_render(-20.0, 4.0), _render(15.0, -3.0)]
    target = _render(5.0, 2.0)
    truth = target.camera
    off = truth.replace(R=rodrigues(np.radians([0.8, -1.2, 0.5])) @ truth.R)  # what landmarks give
    found = locate_by_features(target.image, mesh.vertices, mesh.triangles, photos, off)
    assert found.by == "features"
    assert rotation_angle_deg(found.camera.R, truth.R) < MAX_ROTATION_ERR_DEG
    assert rotation_angle_deg(off.R, truth.R) > 1.0

    # The landmarks say the face is elsewhere than the features' camera puts it: the start is kept.
    X = mesh.vertices[:: len(mesh.vertices) // 40][:40]
    marks = (X, off.project(X))
    kept = locate_by_features(target.image, mesh.vertices, mesh.triangles, photos, off, marks=marks)
    assert kept.by == "landmarks"
    assert kept.camera is off
    assert kept.placement.failure is not None
    assert "landmarks reproject" in kept.placement.failure
