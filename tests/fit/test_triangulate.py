"""Triangulating many points at once gives what one at a time gives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.fit.triangulate import triangulate, triangulate_many
from facesynth.rotation import rodrigues

# Both solve the same 3x3 systems: equal to round-off.
TOL = 1e-9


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
def test_many_at_once_equal_one_at_a_time(seed: int, azimuths: list[float], hidden: float) -> None:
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
        try:
            one = triangulate([c for c, s in zip(cams, seen, strict=True) if s], pixels[i][seen])
        except DegenerateDataError:
            assert not many.ok[i]
            continue
        assert many.ok[i]
        np.testing.assert_allclose(many.point[i], one.point, atol=TOL)
        assert many.rms_px[i] == pytest.approx(one.rms_px, abs=TOL)
        assert many.ray_angle_deg[i] == pytest.approx(one.ray_angle_deg, abs=1e-6)


def test_parallel_rays_are_not_ok_and_shapes_are_checked() -> None:
    cams = _cameras([0.0, 0.0])
    xy = cams[0].project(np.array([[1.0, 2.0, 3.0]]))[0]
    many = triangulate_many(cams, np.array([[xy, xy]]))
    assert not many.ok[0]
    with pytest.raises(InputError, match="pixels"):
        triangulate_many(cams, np.zeros((4, 3, 2)))
