"""A mouth's opening from a photograph's pixels: the dark-red cavity between nose and chin."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.landmarks.evaluate import mouth_opening
from facesynth.paths import data_root


def _face(cavity_px: int) -> tuple[np.ndarray, np.ndarray]:
    """A skin-coloured picture with the 68 marks of a frontal face (eyes 60 px apart) and a
    dark-red square ``cavity_px`` wide where the mouth is."""
    image = np.full((200, 200, 3), (0.8, 0.6, 0.5))
    p = np.zeros((68, 2))
    p[36:42] = (70.0, 80.0)
    p[42:48] = (130.0, 80.0)
    p[30] = (100.0, 110.0)  # nose tip
    p[8] = (100.0, 170.0)  # chin
    if cavity_px:
        a = 140 - cavity_px // 2
        image[a : a + cavity_px, 100 - cavity_px // 2 : 100 - cavity_px // 2 + cavity_px] = (0.35, 0.08, 0.08)
    return image, p


def test_the_cavitys_size_over_the_eyes_distance() -> None:
    for side in (0, 12, 30):
        image, p = _face(side)
        assert mouth_opening(image, p) == pytest.approx(side / 60.0, abs=1e-9)
    image, p = _face(20)
    assert mouth_opening((image * 255).astype(np.uint8), p) == pytest.approx(20 / 60.0)
    with pytest.raises(InputError, match="points"):
        mouth_opening(image, p[:10])
    with pytest.raises(InputError, match="eyes"):
        mouth_opening(image, np.zeros((68, 2)))  # no face's marks
    sixteen = (image * 65535).astype(np.uint16)
    assert mouth_opening(sixteen, p) == pytest.approx(20 / 60.0)


def test_a_shout_is_open_and_a_laugh_less_in_every_view() -> None:
    """nersemble-074: frame 12 is the shout (mouth wide open), frame 20 the laugh, frame 1 the
    relaxed face, seen from three sides."""
    from facesynth.images import load_image
    from facesynth.landmarks import detect_landmarks

    video = data_root() / "data" / "nersemble-074-video"
    for view in range(3):
        opening = {}
        for frame in (1, 12, 20):
            image = np.asarray(load_image(video / f"view{view}_f{frame:03d}.png"))
            opening[frame] = mouth_opening(image, detect_landmarks(image, model="mediapipe").points)
        assert opening[12] > 0.5
        assert opening[12] > 2 * opening[20]
        assert opening[12] > 1.5 * opening[1]
