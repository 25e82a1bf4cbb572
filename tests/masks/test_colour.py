"""Trust in a pixel's colour by the person mask's colour statistics."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.masks.colour import colour_trust, person_probability


def _scene(size: int = 300) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A skin-coloured disc on a pale wall, with a mask that also keeps a sliver of the wall
    beside it (as a cut does between the jaw and the neck); returns image, mask, sliver."""
    rng = np.random.default_rng(1)
    y, x = np.mgrid[:size, :size]
    person = (x - 150) ** 2 + (y - 150) ** 2 < 90**2
    image = np.empty((size, size, 3))
    image[:] = [0.62, 0.60, 0.38]  # a khaki wall
    image[person] = [0.75, 0.55, 0.45]
    image += 0.02 * rng.standard_normal(image.shape)
    sliver = ~person & ((x - 150) ** 2 + (y - 150) ** 2 < 100**2) & (x > 200) & (y > 150)
    return np.clip(image, 0, 1), person | sliver, sliver


def test_the_wall_kept_by_the_mask_is_not_trusted_the_person_is() -> None:
    image, mask, sliver = _scene()
    trust = colour_trust(image, mask)
    # Most of the sliver is not trusted at all (its edge against the person is smoothed).
    assert np.median(trust[sliver]) < 0.1
    person = mask & ~sliver
    assert trust[person].mean() > 0.95
    assert np.all(trust[~mask] == 0.0)
    assert np.all((trust >= 0.0) & (trust <= 1.0))


def test_deep_inside_the_mask_a_wall_coloured_highlight_is_trusted() -> None:
    """A highlight on the cheek can have the wall's colour; far from the outline it is kept."""
    image, mask, _ = _scene()
    image[140:160, 140:160] = [0.62, 0.60, 0.38]
    trust = colour_trust(image, mask)
    assert trust[145:155, 145:155].min() > 0.99


def test_the_probability_is_even_without_two_sides() -> None:
    image, mask, _ = _scene(60)
    assert np.all(person_probability(image, np.ones_like(mask)) == 0.5)
    assert np.all(person_probability(image, np.zeros_like(mask)) == 0.5)


def test_misuse_is_refused() -> None:
    image, mask, _ = _scene(40)
    with pytest.raises(InputError, match="mask"):
        person_probability(image, mask[:10])
    with pytest.raises(InputError, match="image"):
        person_probability(image[..., 0], mask)
    with pytest.raises(InputError, match="bins"):
        person_probability(image, mask, bins=1)
