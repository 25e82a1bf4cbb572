"""Turntable pictures of a textured head."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.render import TexturedMesh, turntable
from facesynth.render.turntable import TURNTABLE_AZIMUTHS, turntable_camera
from facesynth.template import Template


@pytest.mark.parametrize("azimuth", [-90.0, 0.0, 45.0, 180.0])
def test_the_camera_looks_at_the_centre_and_the_sphere_fits(azimuth: float) -> None:
    centre = np.array([1.0, 2.0, 3.0])
    cam = turntable_camera(centre, 10.0, azimuth, 10.0, size=200)
    assert np.allclose(cam.project(centre[None])[0], [99.5, 99.5])
    # The sphere's outline (seen from its centre's distance) stays inside the image.
    d = np.linalg.norm(cam.centre - centre)
    assert cam.f * 10.0 / np.sqrt(d**2 - 100.0) < 100.0


def test_a_strip_shows_the_head_from_every_side(template: Template) -> None:
    mesh = TexturedMesh.from_template(template)
    groups = [name for name, _, _ in mesh.texture_groups()]
    red = {name: np.full((8, 8, 3), (0.9, 0.1, 0.1), dtype=np.float32) for name in groups}
    strip = turntable(mesh, red, size=64)
    assert strip.shape == (64, 64 * len(TURNTABLE_AZIMUTHS), 3)
    for k in range(len(TURNTABLE_AZIMUTHS)):
        panel = strip[:, 64 * k : 64 * (k + 1)]
        head = np.all(np.abs(panel - (0.9, 0.1, 0.1)) < 0.02, axis=2)
        grey = np.all(np.abs(panel - 0.5) < 1e-9, axis=2)
        assert head.mean() > 0.15  # the head, in every view
        assert grey[0].all() or grey[:, 0].all()  # framed with the backdrop around it


def test_bad_arguments_are_refused(template: Template) -> None:
    with pytest.raises(InputError, match="radius"):
        turntable_camera(np.zeros(3), 0.0, 0.0)
    with pytest.raises(InputError, match="azimuths_deg"):
        turntable(TexturedMesh.from_template(template), np.zeros((4, 4, 3)), azimuths_deg=())
