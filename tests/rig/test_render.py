"""A rig drawn with expression-dependent textures: a captured expression's texture appears as
the face makes that expression's shape."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression import Expression, Subject
from facesynth.render import TexturedMesh
from facesynth.rig import PersonalRig, build_rig
from facesynth.rig.render import render_rig, texture_weights
from facesynth.rotation import rodrigues
from facesynth.template import Template

# Flat colours per expression, so a pixel's colour reads as the textures' shares.
COLOURS = {"neutral": (0.5, 0.5, 0.5), "happy": (0.9, 0.2, 0.1), "surprised": (0.1, 0.3, 0.9)}
COLOUR_TOL = 0.03


@pytest.fixture(scope="module")
def coloured(template: Template, person: Subject) -> tuple[Subject, PersonalRig]:
    groups = [name for name, _, _ in TexturedMesh.from_template(template).texture_groups()]
    expressions = {}
    for name, colour in COLOURS.items():
        image = np.broadcast_to(np.asarray(colour, dtype=np.float32), (8, 8, 3)).copy()
        expressions[name] = Expression(name, person.expressions[name].vertices, dict.fromkeys(groups, image))
    subject = Subject("coloured", expressions, neutral="neutral")
    return subject, build_rig(template, subject).rig


def _front(rig: PersonalRig) -> Camera:
    centre = rig.neutral.mean(axis=0)
    R = np.diag([1.0, -1.0, -1.0])  # facing the face (+z toward the camera, y up)
    return Camera.centred(R, -R @ centre + np.array([0.0, 0.0, 70.0]), 900.0, 200, 200)


def _face_colour(image: np.ndarray) -> np.ndarray:
    return image[90:110, 90:110].reshape(-1, 3).mean(axis=0)


def test_a_captured_expressions_texture_comes_with_its_shape(
    template: Template, coloured: tuple[Subject, PersonalRig]
) -> None:
    subject, rig = coloured
    mesh = TexturedMesh.from_template(template)
    cam = _front(rig)
    neutral = _face_colour(render_rig(cam, rig, {}, subject, mesh))
    np.testing.assert_allclose(neutral, COLOURS["neutral"], atol=COLOUR_TOL)
    happy = rig.captured["happy"]
    got = _face_colour(render_rig(cam, rig, happy, subject, mesh))
    np.testing.assert_allclose(got, COLOURS["happy"], atol=COLOUR_TOL)
    half = _face_colour(render_rig(cam, rig, {k: 0.5 * v for k, v in happy.items()}, subject, mesh))
    want = 0.5 * (np.asarray(COLOURS["happy"]) + np.asarray(COLOURS["neutral"]))
    np.testing.assert_allclose(half, want, atol=COLOUR_TOL)
    shares = texture_weights(rig, subject, rig.captured["surprised"])
    assert shares[subject.index("surprised")] == pytest.approx(1.0, abs=0.02)
    assert shares.sum() == pytest.approx(1.0)


def test_the_head_pose_moves_the_face(template: Template, coloured: tuple[Subject, PersonalRig]) -> None:
    subject, rig = coloured
    mesh = TexturedMesh.from_template(template)
    cam = _front(rig)
    still = render_rig(cam, rig, {}, subject, mesh, background=1.0)
    centre = rig.neutral.mean(axis=0)
    R = rodrigues([0.0, np.radians(40.0), 0.0])
    turned = render_rig(cam, rig, {}, subject, mesh, head=(R, centre - R @ centre), background=1.0)
    # The silhouette changes with the turn; the same pose given as (I, 0) changes nothing.
    assert np.mean(np.abs(turned - still)) > 0.01
    same = render_rig(cam, rig, {}, subject, mesh, head=(np.eye(3), np.zeros(3)), background=1.0)
    np.testing.assert_array_equal(same, still)


def test_a_subject_of_another_topology_is_refused(
    template: Template, coloured: tuple[Subject, PersonalRig]
) -> None:
    subject, rig = coloured
    small = PersonalRig(rig.names, rig.neutral[:100], rig.deltas[:, :100])
    with pytest.raises(InputError, match="subject"):
        render_rig(_front(rig), small, {}, subject, TexturedMesh.from_template(template))
