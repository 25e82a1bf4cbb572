"""Person masks cut from the projected model (GrabCut)."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.masks import MaskOptions, person_mask

# The cut runs at a quarter of the resolution of these images: its outline may be off by a few
# pixels of the full image.
MIN_IOU = 0.95


def _scene(size: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 'head' (textured skin disc) on a saturated background; a model silhouette that reaches
    past it on one side (as the template's skull does) and a face part inside it."""
    rng = np.random.default_rng(0)
    y, x = np.mgrid[:size, :size]
    person = (x - 200) ** 2 + (y - 210) ** 2 < 120**2
    image = np.empty((size, size, 3))
    image[:] = [0.1, 0.8, 0.2]
    skin = np.array([0.8, 0.6, 0.5]) + 0.05 * rng.standard_normal((size, size, 3))
    image[person] = skin[person]
    silhouette = (x - 215) ** 2 + (y - 205) ** 2 < 125**2  # shifted and larger: overshoots right
    face = (x - 200) ** 2 + (y - 220) ** 2 < 70**2
    return np.clip(image, 0, 1), person, silhouette, face


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def test_the_cut_follows_the_person_not_the_model() -> None:
    image, person, silhouette, face = _scene()
    cut = person_mask(image, silhouette, face)
    assert _iou(cut.mask, person) >= MIN_IOU
    assert _iou(silhouette, person) < _iou(cut.mask, person)
    # Where the model overshot onto the background, the cut took it back.
    overshoot = silhouette & ~person
    assert cut.mask[overshoot].mean() < 0.1
    assert cut.silhouette_kept < 1.0


def test_the_same_mask_every_time() -> None:
    image, _, silhouette, face = _scene()
    a = person_mask(image, silhouette, face).mask
    b = person_mask(image, silhouette, face).mask
    np.testing.assert_array_equal(a, b)


def test_bad_input_is_refused() -> None:
    image, _, silhouette, face = _scene()
    with pytest.raises(InputError, match="silhouette: expected shape"):
        person_mask(image, silhouette[:10], face)
    with pytest.raises(InputError, match="not in the photograph"):
        person_mask(image, np.zeros_like(silhouette), face)
    with pytest.raises(InputError, match="iterations"):
        MaskOptions(iterations=0)
