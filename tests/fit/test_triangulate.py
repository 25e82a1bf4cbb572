"""Triangulating many points at once gives, per point, the plain least-squares point of its
rays; triangulate() is the one-point case."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit.triangulate import MIN_RAY_ANGLE_RAD, triangulate, triangulate_many
from facesynth.rotation import rodrigues

# The same least squares solved two ways: equal to round-off.
TOL = 1e-9


def _reference(cams: list[Camera], px: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The point nearest the rays (the stacked 3x3 projector rows solved by lstsq), its RMS
    reprojection error and the widest angle between two rays (degrees): one point at a time."""
    rows, rhs, dirs = [], [], []
    for cam, xy in zip(cams, px, strict=True):
        d = cam.ray_directions(xy[None])[0]
        P = np.eye(3) - np.outer(d, d)
        rows.append(P)
        rhs.append(P @ cam.centre)
        dirs.append(d)
    x = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    err = [np.linalg.norm(c.project(x[None])[0] - xy) for c, xy in zip(cams, px, strict=True)]
    widest = max(float(np.arccos(np.clip(a @ b, -1.0, 1.0))) for a in dirs for b in dirs)
    return x, float(np.sqrt(np.mean(np.square(err)))), float(np.degrees(widest))


def _cameras(azimuths: list[float]) -> list[Camera]:
    return [
        Camera.centred(rodrigues(np.radians([0.0, a, 0.0])), np.array([0.0, 0.0, 60.0]), 1000.0, 512, 512)
        for a in azimuths
    ]


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    azimuths=st.lists(st.floats(-40.0, 40.0), min_size=2, max_size=5),
    hidden=st.floats(0.0, 0.6),
)
def test_many_at_once_equal_plain_least_squares(seed: int, azimuths: list[float], hidden: float) -> None:
    rng = np.random.default_rng(seed)
    cams = _cameras(azimuths)
    points = rng.normal(0.0, 5.0, (60, 3))
    pixels = np.stack([c.project(points) + rng.normal(0.0, 0.5, (60, 2)) for c in cams], axis=1)
    pixels[rng.random((60, len(cams))) < hidden] = np.nan
    many = triangulate_many(cams, pixels)
    for i in range(len(points)):
        seen = np.all(np.isfinite(pixels[i]), axis=1)
        assert many.views[i] == seen.sum()
        if seen.sum() < 2:
            assert not many.ok[i]
            assert np.isnan(many.point[i]).all()
            continue
        sub = [c for c, s in zip(cams, seen, strict=True) if s]
        point, rms, angle = _reference(sub, pixels[i][seen])
        if np.radians(angle) < MIN_RAY_ANGLE_RAD:
            assert not many.ok[i]
            with pytest.raises(DegenerateDataError):
                triangulate(sub, pixels[i][seen])
            continue
        assert many.ok[i]
        np.testing.assert_allclose(many.point[i], point, atol=TOL)
        assert many.rms_px[i] == pytest.approx(rms, abs=TOL)
        assert many.ray_angle_deg[i] == pytest.approx(angle, abs=1e-6)
        np.testing.assert_allclose(triangulate(sub, pixels[i][seen]).point, point, atol=TOL)


def test_parallel_rays_are_not_ok_and_shapes_are_checked() -> None:
    cams = _cameras([0.0, 0.0])
    xy = cams[0].project(np.array([[1.0, 2.0, 3.0]]))[0]
    many = triangulate_many(cams, np.array([[xy, xy]]))
    assert not many.ok[0]
    with pytest.raises(InputError, match="pixels"):
        triangulate_many(cams, np.zeros((4, 3, 2)))
