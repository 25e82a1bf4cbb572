"""detail_by_band: blur shows as lost energy in the fine bands, a shift as lost correlation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.texture.metrics import detail_by_band, gradient_energy

# A two-pixel shift decorrelates the finest bands of white noise almost entirely, and leaves
# their energy as it was (to the noise of the estimate).
SHIFTED_FINE_CORRELATION_MAX = 0.2
ENERGY_TOLERANCE = 0.05


@pytest.fixture
def photo() -> np.ndarray:
    rng = np.random.default_rng(3)
    noise = rng.random((160, 160)).astype(np.float32)
    # Detail at every scale: noise plus a smooth shading.
    yy, xx = np.mgrid[:160, :160] / 160.0
    grey = 0.5 * noise + 0.5 * np.sin(3 * xx + 2 * yy).astype(np.float32)
    return np.repeat(grey[..., None], 3, axis=2)


@pytest.fixture
def region() -> np.ndarray:
    m = np.zeros((160, 160), bool)
    m[20:140, 20:140] = True
    return m


def test_the_photograph_itself_has_all_its_detail(photo: np.ndarray, region: np.ndarray) -> None:
    d = detail_by_band(photo, photo, region)
    assert d.energy == pytest.approx((1.0,) * 5)
    assert d.correlation == pytest.approx((1.0,) * 5)


def test_blur_loses_the_fine_bands_and_keeps_the_coarse(photo: np.ndarray, region: np.ndarray) -> None:
    blurred = cv2.GaussianBlur(photo, (0, 0), 1.5)
    d = detail_by_band(blurred, photo, region)
    assert d.energy[0] < 0.3
    assert d.energy[-1] == pytest.approx(1.0, abs=ENERGY_TOLERANCE)
    assert d.correlation[-1] > 0.99


def test_a_shift_keeps_the_energy_and_loses_the_correlation(photo: np.ndarray, region: np.ndarray) -> None:
    shifted = np.roll(photo, 2, axis=1)
    d = detail_by_band(shifted, photo, region)
    # gradient_energy (the held-out sharpness) cannot tell it from the photograph.
    assert gradient_energy(shifted, region) / gradient_energy(photo, region) == pytest.approx(
        1.0, abs=ENERGY_TOLERANCE
    )
    assert d.energy[0] == pytest.approx(1.0, abs=ENERGY_TOLERANCE)
    assert d.correlation[0] < SHIFTED_FINE_CORRELATION_MAX
    assert d.correlation[-1] > 0.99


def test_misuse_is_named(photo: np.ndarray, region: np.ndarray) -> None:
    with pytest.raises(InputError, match="region"):
        detail_by_band(photo, photo, np.zeros_like(region))
    with pytest.raises(InputError, match="edges_px"):
        detail_by_band(photo, photo, region, edges_px=(4.0, 2.0))
    with pytest.raises(InputError, match="expected"):
        detail_by_band(photo[:, :-1], photo, region)
