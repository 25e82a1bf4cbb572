"""Model-based stereo refinement (§2.3) on a rendered synthetic subject."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from facesynth.annotations import Annotations, PointAnnotation
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.fit import FitResult, StereoRefineOptions, fit_annotations, refine_with_stereo
from facesynth.fit.stereo import stereo_points
from facesynth.landmarks import reference_view, to_gray
from facesynth.template import Template
from tests.fit.helpers import photographed_scene

SMOOTHING = 0.01
PRIOR = ("identity",)
POINTS = 600


@dataclass(frozen=True, eq=False)
class Scene:
    annotations: Annotations
    cameras: CameraSet
    grays: dict[str, np.ndarray]
    start: FitResult


@pytest.fixture(scope="module")
def scene(template: Template) -> Scene:
    """Three views of a random subject with a random smooth texture, 68 landmarks labelled as
    the automatic ones are (``ibug0`` ...), the true cameras, and the first fit."""
    shot = photographed_scene(template)
    ann, cams = shot.annotations, shot.cameras
    grays = {view: to_gray(image.astype(np.float32)) for view, image in shot.images.items()}
    start = fit_annotations(ann, cams, template, smoothing=SMOOTHING, prior=PRIOR, refinements=2)
    return Scene(ann, cams, grays, start)


def _old_build_loop(scene: Scene, template: Template, n: int) -> tuple[FitResult, int]:
    """The loop as it stood inline in ``Builder.fit`` before it moved to the fit package."""
    ann, cams, grays, result = scene.annotations, scene.cameras, scene.grays, scene.start
    jaw = frozenset(f"ibug{i}" for i in range(17))
    base_points = tuple(p for p in ann.points if p.label not in jaw)
    used = {p.vertex for p in base_points}
    face = np.arange(0, 6706, dtype=np.int64)  # ICT's narrow face, as the build's sample had it
    sample = np.sort(np.random.default_rng(0).choice(face, size=min(n, len(face)), replace=False))
    ref = reference_view(ann.images)
    side = max(max(i.width, i.height) for i in ann.images.values())
    n_stereo = 0
    for _ in range(2):
        found = stereo_points(
            template,
            result.vertices,
            cams.cameras,
            grays,
            ref,
            sample,
            half_size=max(4, round(7 * side / 1024)),
            search_px=max(6, round(12 * side / 1024)),
            min_score=0.8,
            max_triangulation_px=2.0,
        )
        extra = tuple(
            PointAnnotation(vertex=v, at=dict(at), use="refine", label=f"stereo{v}")
            for v, at in found.at.items()
            if v not in used
        )
        n_stereo = len(extra)
        refined = replace(ann, points=base_points + extra)
        result = fit_annotations(refined, cams, template, smoothing=SMOOTHING, prior=PRIOR, refinements=1)
    return result, n_stereo


def test_refinement_gives_what_the_build_loop_gave(scene: Scene, template: Template) -> None:
    options = StereoRefineOptions(points=POINTS, smoothing=SMOOTHING, prior=PRIOR)
    new = refine_with_stereo(scene.annotations, scene.cameras, template, scene.grays, scene.start, options)
    old, n_old = _old_build_loop(scene, template, POINTS)
    assert new.stereo_points == n_old
    assert n_old > 50  # the scene really exercises the matching
    assert len(new.points_per_round) == 2
    np.testing.assert_array_equal(new.fit.vertices, old.vertices)
    assert new.fit.stages == old.stages
    # The jawline is left out, one refine point per stereo vertex is added.
    labels = [p.label for p in new.annotations.points]
    assert not any(lab in {f"ibug{i}" for i in range(17)} for lab in labels)
    assert sum(1 for lab in labels if lab and lab.startswith("stereo")) == n_old
    assert set(new.found.at) >= {p.vertex for p in new.annotations.points if p.use == "refine"}


def test_window_sizes_scale_with_the_image(scene: Scene) -> None:
    options = StereoRefineOptions(points=1)
    assert options.windows(1024) == (7, 12)
    assert options.windows(512) == (4, 6)
    assert options.windows(2048) == (14, 24)


def test_bad_options_and_missing_photographs_are_refused(scene: Scene, template: Template) -> None:
    with pytest.raises(InputError, match="points"):
        StereoRefineOptions(points=0)
    with pytest.raises(InputError, match="rounds"):
        StereoRefineOptions(points=10, rounds=0)
    grays = dict(scene.grays)
    grays.pop(next(iter(grays)))
    with pytest.raises(InputError, match="grays"):
        refine_with_stereo(
            scene.annotations, scene.cameras, template, grays, scene.start, StereoRefineOptions(points=10)
        )


def test_the_marks_expression_is_held_through_the_refits(scene: Scene, template: Template) -> None:
    """With expression modes, the stereo refits fit identity modes only, on top of the
    expression the marks asked for, which they report as held (and a refinement started from
    the refined fit keeps it)."""
    prior = ("identity", "expression")
    start = fit_annotations(
        scene.annotations, scene.cameras, template, smoothing=SMOOTHING, prior=prior, refinements=2
    )
    assert start.prior is not None
    assert any(not n.startswith("identity") for n in start.prior.coefficients)
    options = StereoRefineOptions(points=POINTS, smoothing=SMOOTHING, prior=prior)
    new = refine_with_stereo(scene.annotations, scene.cameras, template, scene.grays, start, options)
    assert new.fit.prior is not None
    expression = {n: c for n, c in start.prior.coefficients.items() if not n.startswith("identity")}
    # The expression is the marks' (held, not refitted); the identity was refitted.
    assert {n: new.fit.prior.coefficients[n] for n in expression} == expression
    assert new.stereo_points > 50
    again = refine_with_stereo(scene.annotations, scene.cameras, template, scene.grays, new.fit, options)
    assert again.fit.prior is not None
    assert {n: again.fit.prior.coefficients[n] for n in expression} == expression
