"""align_to_neutral: an expression fitted in its own frame, with its own guesses where nothing was
seen, becomes an expression of the neutral that moves only what the expression moves."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.expression import Expression, Subject, synthetic_subject
from facesynth.expression.align import (
    align_subject,
    align_to_neutral,
    seen_vertices,
    still_weights,
)
from facesynth.fit import seat_eyelids
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.template import Template, load_template

# The alignment recovers a known motion to these: the steady skin it aligns on moves a little
# in an expression too ("surprised": 0.07 mm median, 0.17 mm at worst over the moving skin).
ROTATION_TOL_DEG = 0.01
ALIGNED_TOL_CM = 0.02


@pytest.fixture(scope="module")
def template() -> Template:
    return load_template()


@pytest.fixture(scope="module")
def subject(template: Template) -> Subject:
    return synthetic_subject(5, template=template)


def _moved(x: np.ndarray, rvec: np.ndarray, t: np.ndarray) -> np.ndarray:
    return x @ rodrigues(rvec).T + t


def _skin(template: Template) -> np.ndarray:
    skin = np.zeros(template.n_vertices, bool)
    skin[: template.parts["head_and_neck"][1]] = True
    return skin


def _unseated(template: Template, vertices: np.ndarray) -> np.ndarray:
    """(V,) bool: vertices that seating the lids (which the alignment ends with) leaves be."""
    return np.all(seat_eyelids(template, vertices).vertices == vertices, axis=1)


def _back_of_head(template: Template) -> np.ndarray:
    """Skin behind the ears (3 cm behind the template's origin) and above the chin."""
    skin = np.arange(template.parts["head_and_neck"][1])
    v = template.vertices
    return skin[(v[skin, 2] < -3.0) & (v[skin, 1] > v[template.landmarks68[8], 1])]


@settings(max_examples=10, deadline=None)
@given(
    rvec=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    t=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
)
def test_a_moved_expression_is_moved_back_and_keeps_its_motion(
    subject: Subject, template: Template, rvec: list[float], t: list[float]
) -> None:
    neutral = subject.expressions["neutral"].vertices
    truth = subject.expressions["surprised"].vertices
    fitted = _moved(truth, np.array(rvec), np.array(t))
    r = align_to_neutral(fitted, neutral, template)
    assert rotation_angle_deg(r.R @ rodrigues(np.array(rvec)), np.eye(3)) < ROTATION_TOL_DEG
    moving = (r.kept >= 1.0) & _skin(template) & _unseated(template, truth)
    assert moving.sum() > 4000
    assert np.abs(r.vertices[moving] - truth[moving]).max() < ALIGNED_TOL_CM
    # The still skin and the eyeballs are the neutral's exactly: a morph target leaves them be.
    still = (r.kept == 0.0) & _unseated(template, truth)
    assert still[_back_of_head(template)].all()
    assert np.array_equal(r.vertices[still], neutral[still])
    for group in ("eye_left", "eye_right"):
        assert np.array_equal(r.vertices[template.rigid_groups[group]], neutral[template.rigid_groups[group]])


def test_the_neutral_aligned_to_itself_is_itself(subject: Subject, template: Template) -> None:
    neutral = subject.expressions["neutral"].vertices
    r = align_to_neutral(neutral, neutral, template)
    assert r.rotation_deg < 1e-5
    assert r.scale == pytest.approx(1.0)
    assert max(r.expression_weights.values()) < 1e-5
    # (A build's neutral has its lids seated already: seating them again leaves it as it is.)
    assert np.allclose(r.vertices, seat_eyelids(template, neutral).vertices, atol=1e-5)


def test_a_bent_back_of_the_head_is_the_neutrals(subject: Subject, template: Template) -> None:
    """A fit whose shape prior bent the back of the head (nothing saw it) and whose eyeballs sit
    3 mm off: the back and the eyes are the neutral's, the alignment not pulled by the bend."""
    neutral = subject.expressions["neutral"].vertices
    fitted = subject.expressions["happy"].vertices.copy()
    back = _back_of_head(template)
    bent = back[: len(back) // 3]
    fitted[bent, 2] -= 0.8
    for group in ("eye_left", "eye_right"):
        fitted[template.rigid_groups[group]] += [0.3, 0.0, 0.0]
    r = align_to_neutral(fitted, neutral, template)
    assert r.rotation_deg < 0.05
    assert np.linalg.norm(r.vertices[back] - neutral[back], axis=1).max() < 0.05 * 0.8
    eyes = np.concatenate([template.rigid_groups[g] for g in ("eye_left", "eye_right")])
    assert np.array_equal(r.vertices[eyes], neutral[eyes])
    truth = subject.expressions["happy"].vertices
    moving = (r.kept >= 1.0) & _skin(template) & _unseated(template, truth)
    assert np.abs(r.vertices[moving] - truth[moving]).max() < ALIGNED_TOL_CM


def test_skin_no_photograph_saw_keeps_only_what_an_expression_moves(
    subject: Subject, template: Template
) -> None:
    neutral = subject.expressions["neutral"].vertices
    fitted = subject.expressions["amused"].vertices.copy()
    x = template.vertices[:, 0]
    skin = _skin(template)
    seen = ~(skin & (x > 4.0))  # the right side of the head was never photographed
    deep = skin & (x > 6.0)
    fitted[deep] += [0.0, 0.0, 0.4]  # the shape prior guessed a fuller cheek there
    r = align_to_neutral(fitted, neutral, template, seen=seen, neutral_seen=np.ones_like(seen))
    assert r.unseen == int((skin & ~seen).sum())
    share = still_weights(template)[deep, None]
    expected = neutral[deep] + share * (r.scale * fitted[deep] @ r.R.T + r.t - neutral[deep])
    assert np.allclose(r.vertices[deep], expected, atol=1e-9)
    # The same skin, had it been seen, would keep more of the fit where expressions move it a
    # little (from MEASURED_CM).
    seen_all = align_to_neutral(
        fitted, neutral, template, seen=np.ones_like(seen), neutral_seen=np.ones_like(seen)
    )
    gained = seen_all.kept[deep] - r.kept[deep]
    assert gained.min() >= -1e-12
    assert gained.max() > 0.5
    # What was seen, away from the unseen edge and where the expression moves it, is the fit's.
    kept = skin & (x < 1.0) & (still_weights(template) >= 1.0) & _unseated(template, fitted)
    assert np.allclose(r.vertices[kept], fitted[kept], atol=ALIGNED_TOL_CM)


def test_seen_vertices_of_a_frontal_camera(subject: Subject, template: Template) -> None:
    neutral = subject.expressions["neutral"].vertices
    cam = Camera.centred(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 60.0], 1500.0, 640, 480)
    seen = seen_vertices(template, neutral, CameraSet({"front": cam}))
    nose_tip = int(template.landmarks68[30])
    assert seen[nose_tip]
    assert seen[_back_of_head(template)].mean() < 0.01  # (a vertex or two on the outline)


def test_align_subject_moves_the_cameras_with_the_head(subject: Subject, template: Template) -> None:
    rvec, t = np.array([0.0, 0.04, 0.01]), np.array([0.5, -0.2, 0.3])
    cam = Camera.centred(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 60.0], 1500.0, 640, 480)
    fitted = _moved(subject.expressions["sad"].vertices, rvec, t)
    cams = CameraSet({"front": cam})
    given = Subject(
        "s",
        {
            "neutral": Expression("neutral", subject.expressions["neutral"].vertices, cameras=cams),
            "sad": Expression("sad", fitted, cameras=cams),
        },
        "neutral",
    )
    aligned, reports = align_subject(given, template)
    assert set(reports) == {"sad"}
    new_cam = aligned.expressions["sad"].cameras.cameras["front"]  # type: ignore[union-attr]
    r = reports["sad"]
    moved = r.scale * fitted @ r.R.T + r.t
    assert np.abs(new_cam.project(moved) - cam.project(fitted)).max() < 1e-6
    assert aligned.expressions["neutral"] is given.expressions["neutral"]


def test_misuse_is_named(subject: Subject, template: Template) -> None:
    neutral = subject.expressions["neutral"].vertices
    with pytest.raises(InputError, match="expression"):
        align_to_neutral(neutral[:-1], neutral, template)
    with pytest.raises(InputError, match="seen"):
        align_to_neutral(neutral, neutral, template, seen=np.ones(3, bool))
