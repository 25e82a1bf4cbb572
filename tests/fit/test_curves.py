import dataclasses

import numpy as np
import pytest

from facesynth.annotations import Annotations, CurveAnnotation
from facesynth.camera import Camera
from facesynth.errors import AnnotationError, InputError
from facesynth.fit import face_error_mm, fit_annotations
from facesynth.fit.curves import closest_points_on_curve, curve_marks
from facesynth.pose import recover_pose
from facesynth.synth import make_scene
from facesynth.template.polylines import arc_length_fractions, points_along


def frontal_camera() -> Camera:
    return Camera.centred(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 100.0]), 1000.0, 1024, 1024)


def test_points_along_a_curve_by_arc_length() -> None:
    curve = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    np.testing.assert_allclose(arc_length_fractions(curve), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(
        points_along(curve, [0.0, 0.25, 0.75, 1.0]), [[0, 0], [5, 0], [10, 5], [10, 10]]
    )
    with pytest.raises(InputError, match="no length"):
        arc_length_fractions(np.zeros((3, 2)))
    with pytest.raises(InputError, match="at least 2"):
        points_along(np.zeros((1, 2)), [0.5])


def test_curve_marks_follow_the_polyline_whichever_way_it_is_drawn() -> None:
    cam = frontal_camera()
    poly = np.stack([np.linspace(-3, 3, 13), 0.2 * np.linspace(-3, 3, 13) ** 2, np.full(13, 10.0)], axis=1)
    projected = cam.project(poly)
    dense = points_along(projected, np.linspace(0, 1, 200))
    run, fwd = curve_marks(dense, cam, poly)
    np.testing.assert_array_equal(run, np.arange(13))
    np.testing.assert_allclose(fwd, projected, atol=0.5)
    _, back = curve_marks(dense[::-1], cam, poly)
    np.testing.assert_allclose(back, fwd, atol=1e-9)
    # A drawing of the middle part marks only the vertices it covers.
    part = dense[50:150]
    run_p, marks = curve_marks(part, cam, poly)
    assert run_p[0] >= 3
    assert run_p[-1] <= 9
    # Within half a vertex spacing (5 px here): the drawing's ends fall between vertices.
    np.testing.assert_allclose(marks, projected[run_p], atol=2.5)
    _, slid = curve_marks(dense, cam, poly + np.array([0.0, 0.05, 0.0]), slide=True)
    np.testing.assert_allclose(slid, projected, atol=1.0)


def test_closest_points_on_a_curve() -> None:
    curve = np.array([[0.0, 0.0], [10.0, 0.0]])
    np.testing.assert_allclose(closest_points_on_curve(curve, [[3.0, 4.0], [-5.0, 1.0]]), [[3, 0], [0, 0]])


def test_curve_errors(template) -> None:
    scene = make_scene(3, landmarks="pose13", curves=["right_eyebrow"], sigma_px=0.0)
    cams = recover_pose(scene.annotations).to_camera_set()
    ann = scene.annotations
    unknown = Annotations(
        ann.expression, ann.images, ann.points, (CurveAnnotation("left_dimple", ann.curves[0].at),)
    )
    with pytest.raises(InputError, match="polyline 'left_dimple' does not exist"):
        fit_annotations(unknown, cams, template)
    one = {"view0": np.array([[10.0, 10.0]])}
    with pytest.raises(AnnotationError, match="at least 2"):
        Annotations(ann.expression, ann.images, ann.points, (CurveAnnotation("right_eyebrow", one),))
    dot = {next(iter(ann.curves[0].at)): np.array([[500.0, 400.0], [500.0, 400.0]])}
    with pytest.raises(InputError, match=r"no length|no stretch"):
        fit_annotations(
            dataclasses.replace(ann, curves=(CurveAnnotation("right_eyebrow", dot),)), cams, template
        )


def test_curves_constrain_their_polylines(template) -> None:
    curves = ["right_eyebrow", "left_eyebrow", "outer_upper_lip", "outer_lower_lip"]
    scene = make_scene(4, landmarks="pose13", curves=curves, sigma_px=0.0)
    assert {c.polyline for c in scene.annotations.curves} == set(curves)
    assert all(len(c.at) == 3 for c in scene.annotations.curves)
    cams = recover_pose(scene.annotations).to_camera_set()
    result = fit_annotations(scene.annotations, cams, template, refinements=2)
    assert result.stages[-1].curve_points > 60
    only_points = fit_annotations(scene.annotations, cams, template, refinements=0)
    ids = np.concatenate([template.polyline(c) for c in curves])
    before = face_error_mm(only_points.vertices, scene.truth.subject_vertices, region=ids)
    after = face_error_mm(result.vertices, scene.truth.subject_vertices, region=ids)
    assert after < 0.6 * before
