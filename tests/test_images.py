"""Image loading: size limits, unreadable files, EXIF focal lengths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import Photo, exif_focal_px, image_size, load_image, unit_range
from facesynth.paths import data_root


def _jpeg(path: Path, tags: dict[int, object]) -> Path:
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    for k, v in tags.items():
        ifd[k] = v
    Image.fromarray(np.zeros((300, 400, 3), np.uint8)).save(path, exif=exif)
    return path


def test_exif_focal_from_the_35mm_equivalent(tmp_path: Path) -> None:
    # 50 mm on full frame: the diagonal (500 px here) spans 43.27 mm.
    f = exif_focal_px(_jpeg(tmp_path / "a.jpg", {0xA405: 50}))
    assert f == pytest.approx(50 * 500 / 43.2666, rel=1e-4)


def test_exif_focal_from_the_sensor_resolution(tmp_path: Path) -> None:
    f = exif_focal_px(_jpeg(tmp_path / "b.jpg", {0x920A: 4.2, 0xA20E: 1000.0, 0xA210: 4}))
    assert f == pytest.approx(4200.0)


def test_no_exif_no_focal() -> None:
    assert exif_focal_px(data_root() / "data" / "utwente-3cam" / "subject1" / "neutral" / "left.jpg") is None


def test_truncated_jpeg_fails_on_load_not_on_size(tmp_path: Path) -> None:
    src = data_root() / "data" / "utwente-3cam" / "subject1" / "neutral" / "left.jpg"
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(src.read_bytes()[:5000])
    assert image_size(cut) == (1024, 1024)
    with pytest.raises(InputError, match="not a readable image"):
        load_image(cut)


def test_a_photo_must_match_its_camera_size() -> None:
    camera = Camera.centred(np.eye(3), [0.0, 0.0, 50.0], 500.0, 40, 30)
    photo = Photo("front", camera, np.zeros((30, 40, 3), dtype=np.float32))
    assert photo.image.shape == (30, 40, 3)
    with pytest.raises(InputError, match=r"photo 'front': the image is 30x40 but its camera is 40x30"):
        Photo("front", camera, np.zeros((40, 30, 3), dtype=np.float32))


def test_unit_range_scales_integers_by_their_type() -> None:
    assert unit_range(np.array([0, 255], dtype=np.uint8)).tolist() == [0.0, 1.0]
    assert unit_range(np.array([65535], dtype=np.uint16)).tolist() == [1.0]
    half = np.array([0.5], dtype=np.float32)
    assert unit_range(half).tolist() == [0.5]
    assert unit_range(half).dtype == np.float64
