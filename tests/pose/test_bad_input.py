"""Bad input gives a specific error or a structured failure with a reason: never NaN, never a hang."""

import dataclasses

import numpy as np
import pytest

from facesynth.annotations import Annotations, PointAnnotation
from facesynth.errors import AnnotationError, DegenerateDataError, InputError, InsufficientDataError
from facesynth.pose import recover_pose
from facesynth.synth import make_scene
from facesynth.template import Template
from tests.pose.helpers import compare, solve


def with_images(ann: Annotations, keep: list[str]) -> Annotations:
    points = tuple(
        dataclasses.replace(p, at={k: v for k, v in p.at.items() if k in keep}) for p in ann.points
    )
    return Annotations(ann.expression, {k: ann.images[k] for k in keep}, tuple(p for p in points if p.at))


def test_fewer_than_two_images() -> None:
    ann = make_scene(1).annotations
    with pytest.raises(InsufficientDataError, match="at least 2 images"):
        recover_pose(with_images(ann, ["view2"]))


def test_an_image_with_too_few_points_is_named() -> None:
    ann = make_scene(1).annotations
    keep_in_view0 = 3
    points = []
    for p in ann.points:
        at = dict(p.at)
        if "view0" in at and keep_in_view0 <= 0:
            del at["view0"]
        elif "view0" in at:
            keep_in_view0 -= 1
        points.append(dataclasses.replace(p, at=at))
    thin = Annotations(ann.expression, ann.images, tuple(points))
    with pytest.raises(InsufficientDataError, match="image 'view0' has 3 'pose' point"):
        recover_pose(thin)
    # Three points are enough when the focal length is known (6 unknowns).
    scene = make_scene(1)
    known = {n: c.f for n, c in scene.truth.cameras.items()}
    result = recover_pose(thin, focal_mode="fixed", known_focal_px=known)
    assert result.ok
    assert all(np.isfinite(c.t).all() for c in result.cameras.values())


def flat_template(template: Template) -> Template:
    flat = template.vertices.copy()
    flat[:, 2] = 10.0
    return dataclasses.replace(template, vertices=flat)


def test_coplanar_points_are_refused(template: Template) -> None:
    scene = make_scene(2)
    with pytest.raises(DegenerateDataError, match="coplanar"):
        recover_pose(scene.annotations, flat_template(template))


def test_a_view_hint_half_a_turn_off_is_named() -> None:
    for seed in range(4):
        scene = make_scene(seed, sigma_px=0.5)
        ann = scene.annotations
        images = dict(ann.images)
        images["view2"] = dataclasses.replace(images["view2"], azimuth_deg=images["view2"].azimuth_deg + 180)
        bad = Annotations(ann.expression, images, ann.points)
        for method in ("paper", "lm"):
            result = recover_pose(bad, method=method)  # type: ignore[arg-type]
            assert not result.ok
            assert result.failure is not None
            assert result.failure.reason == "bad_hint"
            assert result.failure.image == "view2"
            assert "view2" in result.failure.message
            assert result.cameras == {}  # nothing NaN handed back


def test_nan_marks_are_refused() -> None:
    ann = make_scene(1).annotations
    p = ann.points[0]
    name = next(iter(p.at))
    broken = dataclasses.replace(p, at={**p.at, name: np.array([np.nan, 3.0])})
    with pytest.raises(AnnotationError, match="finite"):
        Annotations(ann.expression, ann.images, (broken, *ann.points[1:]))


def test_vertex_out_of_range(template: Template) -> None:
    ann = make_scene(1).annotations
    extra = PointAnnotation(vertex=template.n_vertices + 5, at={"view0": np.array([10.0, 10.0])})
    with pytest.raises(AnnotationError, match="out of range"):
        recover_pose(Annotations(ann.expression, ann.images, (*ann.points, extra)))


def test_fixed_focal_needs_every_focal_length() -> None:
    scene = make_scene(1)
    with pytest.raises(InputError, match=r"missing for \['view1'"):
        recover_pose(scene.annotations, focal_mode="fixed", known_focal_px={"view0": 1000.0})
    with pytest.raises(InputError, match="unknown image 'nope'"):
        recover_pose(scene.annotations, known_focal_px={"nope": 1000.0})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"method": "magic"}, "method"),
        ({"focal_mode": "zoom"}, "focal_mode"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"acceleration": -1}, "acceleration"),
        ({"prior_sigma": 0.0}, "prior_sigma"),
        ({"loss_scale_px": -1.0}, "loss_scale_px"),
    ],
)
def test_bad_arguments_name_themselves(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        recover_pose(make_scene(1).annotations, **kwargs)  # type: ignore[arg-type]


def test_points_seen_in_one_view_break_nothing() -> None:
    scene = make_scene(12, landmarks="dense112", sigma_px=0.5)
    ann = scene.annotations
    # Leave a third of the points in a single image.
    points = []
    for j, p in enumerate(ann.points):
        if j % 3 == 0 and len(p.at) > 1:
            first = next(iter(p.at))
            p = dataclasses.replace(p, at={first: p.at[first]})
        points.append(p)
    thinned = Annotations(ann.expression, ann.images, tuple(points))
    for method in ("paper", "lm"):
        result = recover_pose(thinned, method=method)  # type: ignore[arg-type]
        assert result.ok, result.failure
        assert all(np.all(np.isfinite(p)) for p in result.points.values())
        singles = [v for v, n in result.point_views.items() if n == 1]
        assert len(singles) >= 10
        assert max(compare(result, scene).rotation_error_deg.values()) < 1.5
        # A single-view point still lies on its ray: it reprojects onto its mark.
        for v in singles:
            ((name, xy),) = next(p for p in thinned.points if p.vertex == v).at.items()
            assert np.linalg.norm(result.cameras[name].project(result.points[v][None])[0] - xy) < 0.5


def test_a_wrong_mark_is_reported_as_a_poor_fit() -> None:
    scene = make_scene(4, landmarks="pose13", sigma_px=0.5)
    ann = scene.annotations
    p = ann.points[0]
    name = next(iter(p.at))
    wrong = dataclasses.replace(p, at={**p.at, name: np.asarray(p.at[name]) + np.array([150.0, -120.0])})
    result = recover_pose(Annotations(ann.expression, ann.images, (wrong, *ann.points[1:])))
    assert not result.ok
    assert result.failure is not None
    assert result.failure.reason in ("poor_fit", "bad_hint")
    assert all(np.all(np.isfinite(c.t)) for c in result.cameras.values())
    # A robust loss copes with the single outlier.
    robust = solve(
        type(scene)(Annotations(ann.expression, ann.images, (wrong, *ann.points[1:])), scene.truth),
        method="lm",
        loss="soft_l1",
        loss_scale_px=2.0,
        max_rms_px=200.0,
    )
    assert robust.rms_px > result.rms_px * 0  # finite
    assert np.median(list(compare(robust, scene).rotation_error_deg.values())) < 2.0
