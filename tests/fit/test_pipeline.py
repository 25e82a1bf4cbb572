"""The fit on synthetic subjects, through pose recovery (the issue's "Show" figures)."""

import dataclasses

import numpy as np
import pytest

from facesynth.annotations import Annotations
from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit import face_error_mm, fit_annotations
from facesynth.pose import recover_pose
from facesynth.synth import MILD_EXPRESSIONS, make_scene

MILD = list(MILD_EXPRESSIONS.values())
TARGET_DENSE_MM = 1.2


def fitted(scene, template, **kwargs):
    pose = recover_pose(scene.annotations)
    assert pose.ok, pose.failure
    return fit_annotations(scene.annotations, pose.to_camera_set(), template, **kwargs)


@pytest.mark.slow
def test_ninety_nine_refine_points_bring_mild_expressions_within_target(template) -> None:
    errors = {"template": [], "13": [], "112": []}
    for k in range(10):
        scene = make_scene(
            600 + k, landmarks="pose13", refine="dense112", sigma_px=0.5, expression=MILD[k % 3]
        )
        truth = scene.truth.subject_vertices
        result = fitted(scene, template)
        only_pose = fitted(scene, template, refinements=0)
        errors["template"].append(face_error_mm(template.vertices, truth))
        errors["13"].append(face_error_mm(only_pose.vertices, truth))
        errors["112"].append(face_error_mm(result.vertices, truth))
        assert [s.name for s in result.stages] == ["template", "pose points", "refinement 1"]
        assert result.stages[-1].constraints >= 100
        assert result.stages[-1].reprojection_rms_px < 1.5
    assert np.mean(errors["112"]) <= TARGET_DENSE_MM
    assert max(errors["112"]) <= 1.5 * TARGET_DENSE_MM
    assert np.mean(errors["112"]) < 0.5 * np.mean(errors["template"])


@pytest.mark.slow
def test_thirteen_points_beat_the_template_on_identity_only_subjects(template) -> None:
    # 13 points do not help every subject (the reference says as much: 2.2 -> 1.9 mm on
    # average); the per-subject change varies by about 0.4 mm, so average over 20 subjects.
    before, after = [], []
    for k in range(20):
        scene = make_scene(700 + k, landmarks="pose13", sigma_px=0.5)
        result = fitted(scene, template)
        before.append(face_error_mm(template.vertices, scene.truth.subject_vertices))
        after.append(face_error_mm(result.vertices, scene.truth.subject_vertices))
    assert np.mean(after) < np.mean(before)


def test_refinement_with_single_view_points_and_repeats(template) -> None:
    scene = make_scene(5, landmarks="pose13", refine="dense112", sigma_px=0.0)
    ann = scene.annotations
    points = []
    for p in ann.points:
        if p.use == "refine" and p.vertex % 4 == 0:
            first = next(iter(p.at))
            p = dataclasses.replace(p, at={first: p.at[first]})
        points.append(p)
    thin = Annotations(ann.expression, ann.images, tuple(points))
    pose = recover_pose(thin)
    result = fit_annotations(thin, pose.to_camera_set(), template, refinements=3)
    assert [s.name for s in result.stages][-3:] == ["refinement 1", "refinement 2", "refinement 3"]
    assert result.stages[-1].single_view > 0
    assert result.stages[-1].reprojection_rms_px <= result.stages[1].reprojection_rms_px
    assert face_error_mm(result.vertices, scene.truth.subject_vertices) < 0.8


def test_fit_bad_input(template) -> None:
    scene = make_scene(5, landmarks="pose13", refine=[5000, 5001], sigma_px=0.0)
    cams = recover_pose(scene.annotations).to_camera_set()
    ann = scene.annotations
    # A refine point whose two marks lie on one ray of the same camera: parallel rays.
    p = next(p for p in ann.points if p.use == "refine")
    name = next(iter(p.at))
    twin = dataclasses.replace(cams, cameras={**cams.cameras, "twin": cams.cameras[name]})
    images = {**ann.images, "twin": dataclasses.replace(ann.images[name], name="twin")}
    bad = dataclasses.replace(p, at={name: p.at[name], "twin": p.at[name]})
    others = tuple(q for q in ann.points if q is not p)
    with pytest.raises(DegenerateDataError, match=f"refine point {p.vertex}.*parallel"):
        fit_annotations(Annotations(ann.expression, images, (*others, bad)), twin, template)
    no_pose = Annotations(ann.expression, ann.images, tuple(q for q in ann.points if q.use == "refine"))
    with pytest.raises(InputError, match="no 'pose' points"):
        fit_annotations(no_pose, cams, template)
    with pytest.raises(InputError, match="no camera for image"):
        fit_annotations(ann, dataclasses.replace(cams, cameras={"view0": cams.cameras["view0"]}), template)


CURVES = [
    "right_eyebrow",
    "left_eyebrow",
    "right_upper_eyelid",
    "right_lower_eyelid",
    "left_upper_eyelid",
    "left_lower_eyelid",
    "outer_upper_lip",
    "outer_lower_lip",
    "inner_upper_lip",
    "inner_lower_lip",
    "jawline",
]
CURVE_IMPROVEMENT = 0.25


@pytest.mark.slow
def test_curves_improve_on_the_thirteen_point_fit(template) -> None:
    only_points, with_curves = [], []
    for k in range(10):
        scene = make_scene(800 + k, landmarks="pose13", curves=CURVES, sigma_px=0.5, expression=MILD[k % 3])
        truth = scene.truth.subject_vertices
        pose = recover_pose(scene.annotations)
        cams = pose.to_camera_set()
        only_points.append(
            face_error_mm(fit_annotations(scene.annotations, cams, template, refinements=0).vertices, truth)
        )
        with_curves.append(
            face_error_mm(fit_annotations(scene.annotations, cams, template, refinements=3).vertices, truth)
        )
    assert np.mean(with_curves) <= (1 - CURVE_IMPROVEMENT) * np.mean(only_points)
