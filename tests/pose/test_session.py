"""One camera model per session: the cameras shared by several expressions are solved jointly."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation
from facesynth.camera import Camera
from facesynth.errors import InputError, InsufficientDataError
from facesynth.pose import (
    PhotoPoseOptions,
    PhotoPoseResult,
    SessionPoseOptions,
    recover_photo_pose,
    recover_session_pose,
)
from facesynth.rotation import rodrigues, rotation_angle_deg, view_direction, view_rotation
from facesynth.template import IBUG_POSE, Template

VIEWS = ("left", "middle", "right")
AZIMUTHS = {"left": -20.0, "middle": 0.0, "right": 20.0}
TRUE_F = 1800.0
SIZE = 1024
# The joint rig, from 4 expressions with 0.7 px noise: relative rotations within this of the
# truth (each expression alone: about as good, but every one different).
RIG_ROTATION_TOL_DEG = 0.5
# Shared unknowns are shared exactly, not approximately.
SHARED_TOL = 1e-9


@dataclass(frozen=True)
class Session:
    """Photographs of several expressions taken with one rig of three cameras."""

    annotations: dict[str, Annotations]
    cameras: dict[str, dict[str, Camera]]  # expression -> view -> true camera
    rig: dict[str, np.ndarray]  # view -> true R_cam_middle


def _session(template: Template, n_expressions: int = 4, sigma_px: float = 0.7, seed: int = 0) -> Session:
    """A rig at -20, 0, 20 deg, 60 cm from the face; the head moves a little between expressions
    and each expression moves the marked points by a few millimetres."""
    rng = np.random.default_rng(seed)
    ids = template.landmarks68[np.array(IBUG_POSE)]
    shape = template.vertices[ids].astype(np.float64) + rng.normal(0.0, 0.2, (len(ids), 3))
    centre = shape.mean(axis=0)
    rig_cams = {}
    for v, az in AZIMUTHS.items():
        R = view_rotation(az, 0.0)
        rig_cams[v] = (R, -R @ (centre + 60.0 * view_direction(az, 0.0)))
    annotations: dict[str, Annotations] = {}
    cameras: dict[str, dict[str, Camera]] = {}
    for e in range(n_expressions):
        name = f"expr{e}"
        # The head's pose in front of the rig: X_rig = Q X_head + tau.
        Q = rodrigues(np.radians(rng.uniform(-6.0, 6.0, 3)))
        tau = centre - Q @ centre + rng.normal(0.0, 1.0, 3)
        pts = shape + rng.normal(0.0, 0.15, shape.shape)
        cameras[name] = {}
        marks: dict[int, dict[str, np.ndarray]] = {int(i): {} for i in ids}
        for v, (R, t) in rig_cams.items():
            cam = Camera.centred(R @ Q, R @ tau + t, TRUE_F, SIZE, SIZE)
            cameras[name][v] = cam
            px = cam.project(pts) + rng.normal(0.0, sigma_px, (len(pts), 2))
            for i, xy in zip(ids, px, strict=True):
                marks[int(i)][v] = xy
        images = {v: ImageInfo(name=v, width=SIZE, height=SIZE, azimuth_deg=AZIMUTHS[v]) for v in VIEWS}
        points = tuple(PointAnnotation(vertex=i, at=at) for i, at in marks.items())
        annotations[name] = Annotations(expression=name, images=images, points=points)
    rig = {v: rig_cams[v][0] @ rig_cams["middle"][0].T for v in VIEWS}
    return Session(annotations, cameras, rig)


def _starts(session: Session, template: Template) -> dict[str, PhotoPoseResult]:
    options = PhotoPoseOptions(focal_mode="shared")
    return {e: recover_photo_pose(a, template, options) for e, a in session.annotations.items()}


@pytest.fixture(scope="module")
def session(template: Template) -> Session:
    return _session(template)


@pytest.fixture(scope="module")
def starts(session: Session, template: Template) -> dict[str, PhotoPoseResult]:
    return _starts(session, template)


def _focal_errors(cameras: dict[str, dict[str, Camera]]) -> list[float]:
    return [abs(c.f / TRUE_F - 1.0) for cams in cameras.values() for c in cams.values()]


def test_same_intrinsics_give_every_photograph_of_a_camera_one_focal_length(
    starts: dict[str, PhotoPoseResult], template: Template
) -> None:
    result = recover_session_pose(
        starts, template, SessionPoseOptions(camera_model="same-intrinsics", focal_mode="per-camera")
    )
    assert result.ok, result.failure
    for v in VIEWS:
        focals = [result.cameras[e][v].f for e in result.cameras]
        assert np.ptp(focals) <= SHARED_TOL * focals[0]
        assert result.focal_px[v] == pytest.approx(focals[0])
    alone = [s.pose.cameras["middle"].f for s in starts.values()]
    assert np.ptp(alone) > 0.01 * TRUE_F  # each expression alone settles on its own
    # The joint focal length is no worse than the worst expression's own.
    assert max(_focal_errors(result.cameras)) <= max(abs(f / TRUE_F - 1.0) for f in alone)
    # And the marks still reproject at the noise level in every expression.
    for e, rms in result.expression_rms_px.items():
        assert rms <= 1.5 * result.start_rms_px[e] + 0.1


def test_a_fixed_rig_is_one_rig_in_every_expression_and_the_true_one(
    session: Session, starts: dict[str, PhotoPoseResult], template: Template
) -> None:
    result = recover_session_pose(starts, template, SessionPoseOptions(camera_model="fixed-rig"))
    assert result.ok, result.failure
    assert result.reference in VIEWS
    for v in VIEWS:
        rel = [cams[v].R @ cams["middle"].R.T for cams in result.cameras.values()]
        for R in rel[1:]:
            assert float(rotation_angle_deg(R, rel[0])) <= 1e-6
        assert float(rotation_angle_deg(rel[0], session.rig[v])) <= RIG_ROTATION_TOL_DEG
        # The rig's own record says the same.
        assert result.reference is not None
        ref = result.rig[result.reference]
        assert np.allclose(ref.R_cam_ref, np.eye(3))
        assert np.allclose(ref.t_cam_ref, 0.0)
    focals = [c.f for cams in result.cameras.values() for c in cams.values()]
    assert np.ptp(focals) <= SHARED_TOL * focals[0]  # focal_mode "shared": one for all


def test_the_camera_set_says_how_it_was_solved(
    starts: dict[str, PhotoPoseResult], template: Template
) -> None:
    result = recover_session_pose(starts, template, SessionPoseOptions(camera_model="fixed-rig"))
    doc = result.camera_set("expr1")
    assert doc.extra["camera_model"] == "fixed-rig"
    assert doc.extra["session_expressions"] == sorted(starts)
    assert set(doc.cameras) == set(VIEWS)
    assert doc.rms_px == result.expression_rms_px["expr1"]
    with pytest.raises(InputError, match="expression"):
        result.camera_set("nope")


def test_known_focal_lengths_stay_known(starts: dict[str, PhotoPoseResult], template: Template) -> None:
    known = dict.fromkeys(VIEWS, TRUE_F)
    result = recover_session_pose(
        starts,
        template,
        SessionPoseOptions(camera_model="fixed-rig", focal_mode="fixed", known_focal_px=known),
    )
    assert result.ok, result.failure
    assert all(c.f == TRUE_F for cams in result.cameras.values() for c in cams.values())


def test_a_mislabelled_rig_is_reported_not_averaged(
    session: Session, starts: dict[str, PhotoPoseResult], template: Template
) -> None:
    """One expression's left and right photographs swapped: no single rig explains them."""
    swap = {"left": "right", "right": "left", "middle": "middle"}
    ann = session.annotations["expr2"]
    points = tuple(replace(p, at={swap[v]: xy for v, xy in p.at.items()}) for p in ann.points)
    bad = dict(starts)
    bad["expr2"] = recover_photo_pose(
        replace(ann, points=points), template, PhotoPoseOptions(focal_mode="shared")
    )
    result = recover_session_pose(bad, template, SessionPoseOptions(camera_model="fixed-rig"))
    assert result.failure is not None
    assert result.failure.reason == "poor_fit"
    assert "same cameras" in result.failure.message
    assert result.failure.image == "expr2"


def test_a_camera_never_beside_the_reference_is_a_clear_error(
    session: Session, starts: dict[str, PhotoPoseResult], template: Template
) -> None:
    ann = session.annotations["expr0"]
    rename = {"left": "extra", "middle": "other", "right": "third"}
    points = tuple(replace(p, at={rename[v]: xy for v, xy in p.at.items()}) for p in ann.points)
    images = {rename[v]: replace(i, name=rename[v]) for v, i in ann.images.items()}
    lone = recover_photo_pose(
        replace(ann, points=points, images=images), template, PhotoPoseOptions(focal_mode="shared")
    )
    with pytest.raises(InsufficientDataError, match="reference camera"):
        recover_session_pose({**starts, "lone": lone}, template, SessionPoseOptions(camera_model="fixed-rig"))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("camera_model", "per-photo"),
        ("camera_model", "tripod"),
        ("focal_mode", "zoom"),
        ("loss_scale_px", 0.0),
        ("shape_sigma_cm", -1.0),
        ("max_evaluations", 0),
    ],
)
def test_bad_options_name_the_field(field: str, value: object) -> None:
    with pytest.raises(InputError, match=field):
        SessionPoseOptions(**{field: value})  # type: ignore[arg-type]


def test_fixed_focal_lengths_need_them() -> None:
    with pytest.raises(InputError, match="known_focal_px"):
        SessionPoseOptions(focal_mode="fixed")


def test_no_expression_is_a_clear_error(template: Template) -> None:
    with pytest.raises(InsufficientDataError, match="at least one"):
        recover_session_pose({}, template)
