import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.fit import seat_mouth_inside, seat_teeth, teeth_in_front
from facesynth.fit.teeth import CLEARANCE_CM, mouth_inside_vertices
from facesynth.rotation import rodrigues
from facesynth.template.shape_model import compose_shape

# The untouched ICT template keeps its upper teeth about this far behind the upper lip (cm):
# pushed forward by PUSH_CM they must come back by PUSH_CM less about that.
TEMPLATE_CLEARANCE_CM = 0.55
PUSH_CM = 1.0
# The seating's views resolve about this much (cm) at the template's size.
PIXEL_CM = 0.03


def _pushed(template, group: str, push_cm: float) -> np.ndarray:
    v = template.vertices.copy()
    v[template.rigid_groups[group]] += [0.0, 0.0, push_cm]  # the template faces +z
    return v


def test_the_template_and_its_mouth_shapes_keep_the_teeth_behind_the_lips(template) -> None:
    for expression in (
        {},
        {"jawOpen": 1.0},
        {"mouthSmile_L": 1.0, "mouthSmile_R": 1.0},
        {"mouthFunnel": 1.0},
    ):
        v = compose_shape(template, expression=expression)
        assert teeth_in_front(template, v) == {"teeth_upper": 0.0, "teeth_lower": 0.0}, expression
        seated = seat_teeth(template, v)
        assert seated.shift_cm == {"teeth_upper": 0.0, "teeth_lower": 0.0}, expression
        np.testing.assert_array_equal(seated.vertices, v)


def test_teeth_through_the_lips_go_back_behind_them_and_nothing_else_moves(template) -> None:
    v = _pushed(template, "teeth_upper", PUSH_CM)
    assert teeth_in_front(template, v)["teeth_upper"] > 0.02
    seated = seat_teeth(template, v)
    assert teeth_in_front(template, seated.vertices) == {"teeth_upper": 0.0, "teeth_lower": 0.0}
    shift = seated.shift_cm["teeth_upper"]
    assert PUSH_CM - TEMPLATE_CLEARANCE_CM - 0.15 < shift < PUSH_CM
    assert seated.shift_cm["teeth_lower"] == 0.0
    upper = template.rigid_groups["teeth_upper"]
    moved = np.any(seated.vertices != v, axis=1)
    assert set(np.nonzero(moved)[0]) == set(upper.tolist())
    # One translation, straight back along the head's forward axis.
    np.testing.assert_allclose(
        seated.vertices[upper] - v[upper], [[0.0, 0.0, -shift]] * len(upper), atol=0.01
    )
    assert seated.in_front_before["teeth_upper"] > 0.02


def test_seating_follows_the_head_wherever_it_is(template) -> None:
    v = _pushed(template, "teeth_lower", 0.8)
    R = rodrigues(np.radians([10.0, 25.0, -5.0]))
    scale, t = 1.3, np.array([3.0, -2.0, 40.0])
    here = seat_teeth(template, v)
    there = seat_teeth(template, scale * v @ R.T + t)
    # The same least shift in the head's own units, to the views' pixel (about 0.03 cm).
    need_here = here.shift_cm["teeth_lower"] - CLEARANCE_CM
    need_there = there.shift_cm["teeth_lower"] - CLEARANCE_CM
    assert need_here > 0.05
    assert need_there == pytest.approx(scale * need_here, abs=PIXEL_CM * scale * 2)
    assert teeth_in_front(template, there.vertices)["teeth_lower"] == 0.0


def test_bad_arguments_are_refused(template) -> None:
    with pytest.raises(InputError, match="clearance_cm"):
        seat_teeth(template, template.vertices, clearance_cm=-1.0)
    with pytest.raises(InputError, match="vertices"):
        seat_teeth(template, template.vertices[:10])


def test_teeth_no_shift_can_hide_stay_and_are_named(template) -> None:
    v = _pushed(template, "teeth_upper", 20.0)  # far outside any face
    seated = seat_teeth(template, v)
    assert seated.unseated == ("teeth_upper",)
    np.testing.assert_array_equal(seated.vertices, v)


def test_non_finite_vertices_are_refused(template) -> None:
    v = template.vertices.copy()
    v[template.landmarks68[30]] = np.nan
    with pytest.raises(InputError, match="vertices"):
        seat_teeth(template, v)


# --- the rest of the mouth's inside (seat_mouth_inside) ---

# Pushed forward by this (cm), the socket comes through the closed lips (by up to 0.47 cm, less
# than a lip's thickness; 3368 frontal pixels of it show, against 4 of the template's).
SOCKET_PUSH_CM = 0.8
# Pushed this far (cm), most of the socket is more than a lip's thickness in front of the lips.
FAR_PUSH_CM = 4.0
# The frontal view's socket pixels after seating may exceed the untouched template's by this
# share of those before (the lips' line, a crease, is resolved to a pixel).
SOCKET_LEFT_SHARE = 0.1


def _socket_pixels(template, v: np.ndarray) -> int:
    """Pixels of a frontal view of the whole head that show the mouth's socket or gums."""
    from facesynth.fit.teeth import _head_axes, _views
    from facesynth.render.raster import rasterize

    forward, up, centre = _head_axes(template, v)
    (cam,) = _views(forward, up, centre, (0.0,))
    frag = rasterize(cam, v, template.triangles)
    first = template.triangles[frag.triangle[frag.triangle >= 0], 0]
    inside = np.zeros(len(v), dtype=bool)
    for part in ("mouth_socket", "gums_and_tongue"):
        inside[slice(*template.parts[part])] = True
    return int(inside[first].sum())


def test_the_template_and_its_mouth_shapes_keep_their_inside(template) -> None:
    for expression in (
        {},
        {"jawOpen": 1.0},
        {"mouthSmile_L": 1.0, "mouthSmile_R": 1.0},
        {"mouthFunnel": 1.0},
    ):
        v = compose_shape(template, expression=expression)
        seated = seat_mouth_inside(template, v)
        assert seated.moved == {"mouth_socket": 0, "gums_and_tongue": 0}, expression
        np.testing.assert_array_equal(seated.vertices, v)


def test_a_socket_through_the_lips_goes_back_and_nothing_else_moves(template) -> None:
    v = template.vertices.copy()
    socket = np.arange(*template.parts["mouth_socket"])
    v[socket] += [0.0, 0.0, SOCKET_PUSH_CM]
    before, untouched = _socket_pixels(template, v), _socket_pixels(template, template.vertices)
    assert before > untouched + 1000
    seated = seat_mouth_inside(template, v)
    assert seated.moved["mouth_socket"] > 0
    assert 0.0 < seated.depth_cm["mouth_socket"] < SOCKET_PUSH_CM + 0.1
    after = _socket_pixels(template, seated.vertices)
    assert after <= untouched + SOCKET_LEFT_SHARE * before, (untouched, before, after)
    moved = np.any(seated.vertices != v, axis=1)
    assert set(np.nonzero(moved)[0]) <= set(socket.tolist())
    # Straight back along the head's forward axis (+z for the template), never forward.
    np.testing.assert_allclose(seated.vertices[:, :2], v[:, :2], atol=1e-9)
    assert np.all(seated.vertices[:, 2] <= v[:, 2])
    assert seat_mouth_inside(template, seated.vertices).moved["mouth_socket"] == 0


def test_the_tongue_is_not_the_inside_that_stays_in(template) -> None:
    """The tongue and the lower gums (below the bite) may come out through an open mouth; the
    upper gums and the palate are above it."""
    gums = np.arange(*template.parts["gums_and_tongue"])
    upper = mouth_inside_vertices(template)["gums_and_tongue"]
    upper_teeth = template.vertices[template.rigid_groups["teeth_upper"]]
    assert 0 < len(upper) < len(gums)
    assert np.all(template.vertices[upper, 1] > upper_teeth[:, 1].min() - 0.5)
    low = np.setdiff1d(gums, upper)
    assert np.median(template.vertices[low, 1]) < upper_teeth[:, 1].min()


def test_what_is_further_out_than_a_lip_is_thick_stays(template) -> None:
    """A socket pushed far out (more than a lip's thickness in front of the skin) is something
    else seen through the mouth, not the inside come through the lips: it is left alone."""
    v = template.vertices.copy()
    socket = np.arange(*template.parts["mouth_socket"])
    v[socket] += [0.0, 0.0, FAR_PUSH_CM]
    seated = seat_mouth_inside(template, v)
    ahead = seated.depth_cm["mouth_socket"]
    assert ahead < 1.0
    # Only what is within a lip's thickness of the skin moved; most of the socket did not.
    assert seated.moved["mouth_socket"] < 0.5 * len(socket)


def test_seating_the_inside_refuses_bad_arguments(template) -> None:
    with pytest.raises(InputError, match="clearance_cm"):
        seat_mouth_inside(template, template.vertices, clearance_cm=float("nan"))
    with pytest.raises(InputError, match="vertices"):
        seat_mouth_inside(template, template.vertices[:10])
