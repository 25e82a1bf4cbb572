"""The animation's portrait camera looks at the face's centre; a rig track plays the rig."""

import numpy as np
import pytest

from facesynth.animation import Keyframe, Timeline, render_frames
from facesynth.animation.render import default_camera
from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.expression.model import Expression, Subject
from facesynth.render import TexturedMesh
from facesynth.rig import build_rig
from facesynth.rig.render import render_rig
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


def test_a_rig_track_is_played_by_the_rig(template: Template) -> None:
    """A timeline with a rig track draws the person's rig at its weights (ARKit names), textured
    as :func:`facesynth.rig.render.render_rig` textures it; without the rig it is refused."""
    subject = synthetic_subject(2, template=template, textures=True, texture_size=64)
    rig = build_rig(template, subject, correct=False).rig
    tl = Timeline(duration=1.0, tracks={"rig": [Keyframe(0.0, {}), Keyframe(1.0, {"jawOpen": 1.0})]}, fps=2.0)
    frames = list(render_frames(tl, subject, template, size=128, rig=rig))
    assert len(frames) == 3
    cam = default_camera(subject, 128)
    mesh = TexturedMesh.from_template(template)
    for frame, weights in ((frames[0], {}), (frames[2], {"jawOpen": 1.0})):
        want = render_rig(cam, rig, weights, subject, mesh, supersample=1)
        assert np.mean(np.abs(frame - want)) < 1e-4
    assert np.mean(np.abs(frames[2] - frames[0])) > 1e-3  # the jaw opened
    with pytest.raises(InputError, match="rig track"):
        next(render_frames(tl, subject, template, size=128))
