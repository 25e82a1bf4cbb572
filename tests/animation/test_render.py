"""The animation's portrait camera looks at the face's centre."""

import numpy as np

from facesynth.animation.render import default_camera
from facesynth.expression.model import Expression, Subject
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import Template


def test_the_default_camera_looks_at_the_face_centre(template: Template) -> None:
    rng = np.random.default_rng(0)
    vertices = template.vertices + rng.normal(0.0, 0.3, template.vertices.shape)
    subject = Subject("s", {"neutral": Expression("neutral", vertices)})
    cam = default_camera(subject, 256, 20.0, -5.0)
    # The centre as the camera always computed it: the face part's bounding-box centre.
    face = vertices[: min(len(vertices), template.regions["face"][1])]
    centre = 0.5 * (face.min(axis=0) + face.max(axis=0))
    eye = centre + 60.0 * view_direction(20.0, -5.0)
    R = view_rotation(20.0, -5.0)
    np.testing.assert_array_equal(cam.R, R)
    np.testing.assert_array_equal(cam.t, -R @ eye)
    assert np.allclose(cam.centre, eye)
    assert cam.width == cam.height == 256
