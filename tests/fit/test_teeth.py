import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.fit import seat_teeth, teeth_in_front
from facesynth.fit.teeth import CLEARANCE_CM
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
