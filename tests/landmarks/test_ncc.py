"""Correlation matching: recovers known shifts, and its confidence drops for wrong guesses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.errors import InputError
from facesynth.images import load_image
from facesynth.landmarks import detect_landmarks, match_points, to_gray
from facesynth.paths import data_root

SUBPIXEL_TOL_PX = 0.25
WRONG_GUESS_MAX_SCORE = 0.6


def _face() -> tuple[np.ndarray, np.ndarray]:
    image = load_image(data_root() / "data" / "utwente-3cam" / "subject1" / "neutral" / "middle.jpg")
    return to_gray(image), detect_landmarks(image).points


def _shift(gray: np.ndarray, dx: float, dy: float) -> np.ndarray:
    import cv2

    M = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    return np.asarray(cv2.warpAffine(gray, M, gray.shape[::-1], flags=cv2.INTER_CUBIC), dtype=np.float32)


@given(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0))
def test_known_shift_is_recovered(dx: float, dy: float) -> None:
    gray, pts = FACE
    moved = _shift(gray, dx, dy)
    ids = np.arange(17, 68)
    m = match_points(gray, pts[ids], moved, pts[ids], half_size=11, search_px=9)
    good = m.score > 0.9
    assert good.mean() > 0.8
    err = np.linalg.norm(m.xy[good] - (pts[ids][good] + (dx, dy)), axis=1)
    assert np.median(err) < SUBPIXEL_TOL_PX


def test_a_wrong_guess_gets_low_confidence() -> None:
    """Points searched for in the wrong place (around other landmarks) correlate poorly, while
    the same points searched for around their own position correlate near 1."""
    gray, pts = FACE
    ids = np.array([30, 36, 39, 42, 45, 48, 54])  # nose tip, eye corners, mouth corners
    right = match_points(gray, pts[ids], gray, pts[ids] + 2.0, half_size=11, search_px=6)
    wrong = match_points(gray, pts[ids], gray, pts[ids] + np.array([0.0, 60.0]), half_size=11, search_px=6)
    assert np.all(right.score > 0.95)
    assert np.median(wrong.score) < WRONG_GUESS_MAX_SCORE


def test_points_near_the_border_are_not_matched() -> None:
    gray, _ = FACE
    m = match_points(gray, np.array([[2.0, 2.0]]), gray, np.array([[3.0, 3.0]]))
    assert not m.matched[0]
    np.testing.assert_array_equal(m.xy, [[3.0, 3.0]])
    with pytest.raises(InputError, match="reference_xy"):
        match_points(gray, np.zeros((3, 2)), gray, np.zeros((2, 2)))


FACE = _face()
