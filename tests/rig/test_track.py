"""Performance capture: landmarks of a face the rig made, with known weights and head motion,
give those weights and that motion back."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.rig import PersonalRig
from facesynth.rig.track import RigTracker, TrackOptions, place_cameras
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.template import Template

# The figures: weights within 0.1 (mean absolute over the active shapes), the head's
# rotation within 1 degree, from 68 marks with 0.3 px of noise.
WEIGHT_TOL = 0.1
ROTATION_TOL_DEG = 1.0
NOISE_PX = 0.3
# Shapes that the 68 marks see (the lids, brows, lips and jaw move marks).
ACTIVE = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "eyeBlink_L", "browInnerUp_R", "mouthPucker")
# The rig's frame (y up, the face toward +z) seen by a camera 60 cm in front (OpenCV: y down).
FACING = np.diag([1.0, -1.0, -1.0])


def _active_error(rig: PersonalRig, weights: np.ndarray, truth: dict[str, float]) -> float:
    """The mean absolute weight error over the moving shapes."""
    got = dict(zip(rig.names, weights, strict=True))
    return float(np.mean([abs(got[n] - truth.get(n, 0.0)) for n in ACTIVE]))


def _sequence(n: int) -> tuple[list[dict[str, float]], list[np.ndarray]]:
    t = np.linspace(0.0, 1.0, n)
    weights = []
    rotations = []
    for k, s in enumerate(t):
        w = {name: float(0.5 - 0.5 * np.cos(2 * np.pi * s * (1 + i % 3))) for i, name in enumerate(ACTIVE)}
        weights.append({} if k == 0 else w)
        yaw, pitch = np.radians(20.0 * np.sin(2 * np.pi * s)), np.radians(8.0 * np.sin(4 * np.pi * s))
        rotations.append(FACING @ rodrigues([pitch, yaw, 0.0]))
    return weights, rotations


def test_known_weights_and_head_motion_come_back(transferred: PersonalRig, template: Template) -> None:
    rng = np.random.default_rng(0)
    cam = Camera(R=np.eye(3), t=np.zeros(3), f=900.0, cx=320.0, cy=240.0, width=640, height=480)
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    centre = transferred.neutral[ids].mean(axis=0)
    tracker = RigTracker(transferred, ids, cam, TrackOptions(smooth=0.0))
    weights, rotations = _sequence(40)
    errors, angles = [], []
    for k, (w, R) in enumerate(zip(weights, rotations, strict=True)):
        X = transferred.vertices(w)[ids]
        c = (X - centre) @ R.T + np.array([0.0, 0.0, 60.0])
        marks = 900.0 * c[:, :2] / c[:, 2:] + np.array([320.0, 240.0])
        marks += rng.normal(0.0, NOISE_PX, marks.shape)
        if k == 0:
            assert tracker.calibrate(marks) < 2 * NOISE_PX  # the neutral: nothing to take off
            continue
        fit = tracker.fit(marks)
        errors.append(_active_error(transferred, fit.weights, w))
        angles.append(rotation_angle_deg(fit.R, R))
        assert fit.rms_px < 3 * NOISE_PX
    assert np.mean(errors) < WEIGHT_TOL
    assert max(angles) < ROTATION_TOL_DEG


def test_the_calibration_takes_an_actors_own_neutral_off(
    transferred: PersonalRig, template: Template
) -> None:
    """Marks of a relaxed face that are not the rig's neutral (another person's proportions)
    read as no expression after the calibration, and as one before."""
    cam = Camera(R=np.eye(3), t=np.zeros(3), f=900.0, cx=320.0, cy=240.0, width=640, height=480)
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    X = transferred.neutral[ids].copy()
    X[48:68] *= np.array([1.08, 1.0, 1.0])  # a wider mouth than the rig's
    c = (X - X.mean(axis=0)) @ FACING.T + np.array([0.0, 0.0, 60.0])
    marks = 900.0 * c[:, :2] / c[:, 2:] + np.array([320.0, 240.0])
    raw = RigTracker(transferred, ids, cam).fit(marks)
    tracker = RigTracker(transferred, ids, cam)
    tracker.calibrate(marks)
    calibrated = tracker.fit(marks)
    assert calibrated.weights.max() < 0.02
    assert raw.weights.max() > 0.1


def test_bad_input_is_named(transferred: PersonalRig, template: Template) -> None:
    cam = Camera(R=np.eye(3), t=np.zeros(3), f=900.0, cx=320.0, cy=240.0, width=640, height=480)
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    with pytest.raises(InputError, match="landmark_vertices"):
        RigTracker(transferred, ids[:3], cam)
    tracker = RigTracker(transferred, ids, cam)
    with pytest.raises(InputError, match="points"):
        tracker.fit(np.zeros((10, 2)))
    with pytest.raises(DegenerateDataError, match="usable marks"):
        tracker.fit(np.full((68, 2), np.nan))
    with pytest.raises(InputError, match="rounds"):
        TrackOptions(rounds=0)


def _views(centre: np.ndarray) -> list[Camera]:
    """Three cameras 60 cm from ``centre``, at -35, 0 and +35 degrees about the vertical."""
    cams = []
    for yaw in (-35.0, 0.0, 35.0):
        R = FACING @ rodrigues([0.0, np.radians(yaw), 0.0])
        t = -R @ centre + np.array([0.0, 0.0, 60.0])
        cams.append(Camera(R=R, t=t, f=900.0, cx=320.0, cy=240.0, width=640, height=480))
    return cams


def test_several_views_give_the_weights_and_the_head_back(
    transferred: PersonalRig, template: Template
) -> None:
    """Three synchronised views placed at the first (relaxed) frame, then tracked together:
    the same figures as one view, the head's rotation in the cameras' frame; a view that loses
    the face (all its marks NaN) is left out of that frame."""
    rng = np.random.default_rng(1)
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    centre = transferred.neutral[ids].mean(axis=0)
    truth = _views(centre)
    weights, rotations = _sequence(30)
    unplaced = [c.replace(R=np.eye(3), t=np.zeros(3)) for c in truth]
    tracker: RigTracker | None = None
    errors, angles = [], []
    for k, (w, R) in enumerate(zip(weights, rotations, strict=True)):
        R_head = FACING.T @ R  # the head's turn in the cameras' frame
        X = (transferred.vertices(w)[ids] - centre) @ R_head.T + centre
        marks = np.stack([c.project(X) for c in truth]) + rng.normal(0.0, NOISE_PX, (3, len(ids), 2))
        if k == 0:
            placed = place_cameras(transferred, ids, unplaced, marks)
            for got, want in zip(placed, truth, strict=True):
                assert rotation_angle_deg(got.R, want.R) < ROTATION_TOL_DEG
                assert np.linalg.norm(got.centre - want.centre) < 0.5  # cm
            tracker = RigTracker(transferred, ids, placed, TrackOptions(smooth=0.0))
            assert tracker.calibrate(marks) < 2 * NOISE_PX
            continue
        assert tracker is not None
        if k == 10:
            marks[2] = np.nan
        fit = tracker.fit(marks)
        assert fit.view_rms_px.shape == (3,)
        assert np.isnan(fit.view_rms_px[2]) == (k == 10)
        errors.append(_active_error(transferred, fit.weights, w))
        angles.append(rotation_angle_deg(fit.R, R_head))
        assert fit.rms_px < 3 * NOISE_PX
    assert np.mean(errors) < WEIGHT_TOL
    assert max(angles) < ROTATION_TOL_DEG


def test_several_views_need_their_points_and_cameras(transferred: PersonalRig, template: Template) -> None:
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    cams = _views(transferred.neutral[ids].mean(axis=0))
    tracker = RigTracker(transferred, ids, cams)
    with pytest.raises(InputError, match="points"):
        tracker.fit(np.zeros((68, 2)))  # one view's points for three cameras
    with pytest.raises(InputError, match="camera"):
        RigTracker(transferred, ids, [])
    with pytest.raises(InputError, match="camera"):
        RigTracker(transferred, ids, None)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="points"):
        tracker.fit([["a", "b"]] * 68)
    with pytest.raises(InputError, match="landmark_vertices"):
        place_cameras(transferred, [10**9] * 68, cams, np.zeros((3, 68, 2)))
    marks = np.zeros((3, 68, 2))
    marks[1, 5:] = np.nan
    with pytest.raises(DegenerateDataError, match="view 1"):
        place_cameras(transferred, ids, cams, marks)
