"""The eyelids stay over the eyeballs."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.fit import lids_inside, seat_eyelids
from facesynth.fit.eyelids import LID_RADIUS_CM
from facesynth.rotation import rodrigues
from facesynth.template.shape_model import compose_shape

# The template's own blink and squint shapes press their lids up to 0.06 cm into the eyeballs:
# seating moves them no more than this (cm).
TEMPLATE_TOUCH_CM = 0.1
PUSH_CM = 0.3


def _lid_pushed_in(template, push_cm: float = PUSH_CM) -> tuple[np.ndarray, np.ndarray]:
    """The template with the skin over the left eyeball's front (the closed lid's place)
    pulled toward the eyeball's centre, fading out within a centimetre: the white of the eye
    shows through it. Returns the vertices and the ones pulled."""
    v = template.vertices.copy()
    ball = template.rigid_groups["eye_left"]
    centre = v[ball].mean(axis=0)
    front = v[ball][np.argmax(v[ball][:, 2])]
    start, stop = template.parts["face"]
    face = np.arange(start, stop)
    w = np.clip(1.0 - np.linalg.norm(v[face] - front, axis=1) / 1.0, 0.0, 1.0)
    toward = (v[face] - centre) / np.linalg.norm(v[face] - centre, axis=1)[:, None]
    v[face] -= push_cm * w[:, None] * toward
    return v, face[w > 0]


def test_the_template_and_its_eye_shapes_keep_their_lids(template) -> None:
    seated = seat_eyelids(template, template.vertices)
    assert seated.inside_before == {"eye_left": 0, "eye_right": 0}
    np.testing.assert_array_equal(seated.vertices, template.vertices)
    for expression in ({"eyeBlink_L": 1.0, "eyeBlink_R": 1.0}, {"eyeSquint_L": 1.0, "cheekSquint_R": 1.0}):
        v = compose_shape(template, expression=expression)
        moved = np.linalg.norm(seat_eyelids(template, v).vertices - v, axis=1)
        assert moved.max() < TEMPLATE_TOUCH_CM, expression


def test_a_lid_through_its_eyeball_goes_back_over_it_and_nothing_far_moves(template) -> None:
    v, lid = _lid_pushed_in(template)
    count, depth = lids_inside(template, v)["eye_left"]
    assert count > 20
    assert depth > 0.1
    seated = seat_eyelids(template, v)
    assert seated.inside_before["eye_left"] == count
    assert seated.inside_before["eye_right"] == 0
    assert lids_inside(template, seated.vertices) == {"eye_left": (0, 0.0), "eye_right": (0, 0.0)}
    moved = np.linalg.norm(seated.vertices - v, axis=1)
    # The eyeballs, the other eye and everything beyond the lids' neighbourhood stay.
    for group in template.rigid_groups.values():
        assert moved[group].max() == 0.0
    centre = template.vertices[template.rigid_groups["eye_left"]].mean(axis=0)
    far = np.linalg.norm(template.vertices - centre, axis=1) >= LID_RADIUS_CM
    assert moved[far].max() == 0.0
    # The deepest lid vertex came back out at least as far as it was in, and the skin's shape
    # came back toward the template's (each edge's vector nearer the template's), not creased.
    assert moved[lid].max() >= depth - 0.01
    start, stop = template.parts["face"]
    e = template.triangles[np.all((template.triangles >= start) & (template.triangles < stop), axis=1)]
    e = e[:, [0, 1]]
    T = template.vertices

    def crease(m: np.ndarray) -> float:
        return float(np.linalg.norm((m[e[:, 0]] - m[e[:, 1]]) - (T[e[:, 0]] - T[e[:, 1]]), axis=1).max())

    assert crease(seated.vertices) < crease(v)
    # The lashes came out with their lid.
    lashes = np.arange(*template.regions["eyelashes"])
    assert moved[lashes].max() > 0.5 * depth


def test_seating_follows_the_head_wherever_it_is(template) -> None:
    v, _ = _lid_pushed_in(template)
    R = rodrigues(np.radians([10.0, 25.0, -5.0]))
    scale, t = 1.3, np.array([3.0, -2.0, 40.0])
    here = seat_eyelids(template, v).vertices
    there = seat_eyelids(template, scale * v @ R.T + t)
    assert lids_inside(template, there.vertices)["eye_left"] == (0, 0.0)
    np.testing.assert_allclose(there.vertices, scale * here @ R.T + t, atol=1e-6 * scale * 50)


def test_bad_vertices_are_refused(template) -> None:
    with pytest.raises(InputError, match="vertices"):
        seat_eyelids(template, template.vertices[:10])
    v = template.vertices.copy()
    v[0] = np.nan
    with pytest.raises(InputError, match="vertices"):
        seat_eyelids(template, v)
