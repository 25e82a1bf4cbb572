"""Performance capture: landmarks of a face the rig made, with known weights and head motion,
give those weights and that motion back."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.rig import PersonalRig
from facesynth.rig.track import RigTracker, TrackOptions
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
        got = dict(zip(transferred.names, fit.weights, strict=True))
        errors.append(np.mean([abs(got[n] - w.get(n, 0.0)) for n in ACTIVE]))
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
