"""The part of a photograph that is the person for certain, from its marks."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.masks import marked_face, person_mask


def _ring(cx: float, cy: float, r: float, n: int = 17) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)


def test_the_hull_of_the_marks_eroded() -> None:
    marks = _ring(100, 120, 50)
    face = marked_face(marks, 200, 240)
    assert face.shape == (240, 200)
    assert face[120, 100]
    assert not face[120, 152]
    assert not face[5, 5]
    # Eroded by 3 % of its 100 px height: 3 px inside the marks.
    assert not face[120, 148]
    assert face[120, 145]
    assert face.sum() < np.pi * 50**2


def test_a_model_face_past_the_person_is_not_kept_as_certain() -> None:
    """The projected face part reaches past the person's cheek onto the background (as the
    template's far cheek does from 25 deg): counted as certain it kept the background in the
    mask; held to the marks' hull, the cut takes it back."""
    size = 400
    rng = np.random.default_rng(0)
    y, x = np.mgrid[:size, :size]
    person = (x - 200) ** 2 + (y - 210) ** 2 < 120**2
    image = np.zeros((size, size, 3))
    skin = np.array([0.8, 0.6, 0.5]) + 0.05 * rng.standard_normal((size, size, 3))
    image[person] = skin[person]
    image = np.clip(image, 0, 1)
    silhouette = (x - 215) ** 2 + (y - 205) ** 2 < 125**2
    core = (x - 215) ** 2 + (y - 215) ** 2 < 115**2  # past the person on the right
    overshoot = core & ~person
    assert overshoot.sum() > 500
    before = person_mask(image, silhouette, core).mask
    held = core & marked_face(_ring(200, 215, 100), size, size)
    after = person_mask(image, silhouette, held).mask
    assert before[overshoot].mean() > 0.5
    assert after[overshoot].mean() < 0.1
    assert after[person].mean() > 0.97


def test_misuse_is_refused() -> None:
    with pytest.raises(InputError, match="at least 3 marks"):
        marked_face(np.zeros((2, 2)), 10, 10)
    with pytest.raises(InputError, match="points"):
        marked_face(np.full((4, 2), np.nan), 10, 10)
