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
# ICT's blink lifts the socket's lining off the eyeball by 0.28 cm, behind the closing lid.
BLINK_LIFT_CM = 0.3
LINING_LIFT_CM = 0.5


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
    assert seated.lining_lift_cm == {"eye_left": 0.0, "eye_right": 0.0}
    np.testing.assert_array_equal(seated.vertices, template.vertices)
    skin = np.arange(*template.parts["face"])
    for expression in ({"eyeBlink_L": 1.0, "eyeBlink_R": 1.0}, {"eyeSquint_L": 1.0, "cheekSquint_R": 1.0}):
        v = compose_shape(template, expression=expression)
        seated = seat_eyelids(template, v)
        moved = np.linalg.norm(seated.vertices - v, axis=1)
        # The lids stay; a lining the blink lifted with its lid (hidden by it) may go back.
        assert moved[skin].max() < TEMPLATE_TOUCH_CM, expression
        assert max(seated.lining_lift_cm.values()) < BLINK_LIFT_CM, expression


def _lining_lifted(template, lift_cm: float) -> tuple[np.ndarray, np.ndarray]:
    """The template with the left eye socket's lining moved ``lift_cm`` straight out from its
    eyeball (as fits of closed eyes left it: through the lids). Returns the vertices and the
    lining's ids."""
    v = template.vertices.copy()
    centre = v[template.rigid_groups["eye_left"]].mean(axis=0)
    sockets = np.arange(*template.regions["eye_sockets"])
    lining = sockets[np.linalg.norm(v[sockets] - centre, axis=1) < LID_RADIUS_CM]
    out = (v[lining] - centre) / np.linalg.norm(v[lining] - centre, axis=1)[:, None]
    v[lining] += lift_cm * out
    return v, lining


def test_a_socket_lining_through_the_lids_goes_back_around_its_eyeball(template) -> None:
    from facesynth.render import TexturedMesh, rasterize
    from facesynth.render.turntable import turntable_camera

    v, lining = _lining_lifted(template, LINING_LIFT_CM)
    seated = seat_eyelids(template, v)
    assert seated.lining_lift_cm["eye_left"] == pytest.approx(LINING_LIFT_CM, abs=0.01)
    assert seated.lining_lift_cm["eye_right"] == 0.0
    np.testing.assert_allclose(seated.vertices[lining], template.vertices[lining], atol=0.01)
    # Nothing else moves: the lids are where the photographs put them.
    others = np.setdiff1d(np.arange(template.n_vertices), lining)
    np.testing.assert_array_equal(seated.vertices[others], v[others])

    def socket_seen(vertices: np.ndarray) -> int:
        mesh = TexturedMesh.from_template(template, vertices)
        face = vertices[: template.parts["face"][1]]
        cam = turntable_camera(0.5 * (face.min(0) + face.max(0)), 12.0, 20.0, 0.0, 800)
        frag = rasterize(cam, mesh.vertices, mesh.triangles)
        vid = mesh.triangles[np.maximum(frag.triangle, 0), 0]
        return int((frag.mask & np.isin(vid, lining)).sum())

    assert socket_seen(v) > 50
    assert socket_seen(seated.vertices) == socket_seen(template.vertices)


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
