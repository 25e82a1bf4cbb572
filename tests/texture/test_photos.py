"""Loading the photographs a texture is taken from: files, cameras and sizes checked, errors name
the image and the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facesynth.annotations import Annotations, ImageInfo
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError, ProjectError
from facesynth.images import load_image, save_image
from facesynth.texture import load_photos


def _camera(width: int, height: int) -> Camera:
    return Camera.centred(np.eye(3), [0.0, 0.0, 50.0], 500.0, width, height)


def _scene(tmp_path: Path, sizes: dict[str, tuple[int, int]]) -> tuple[Annotations, CameraSet]:
    """Annotations listing one 40x30 PNG per view (its file named VIEW.png) and 40x30 cameras;
    ``sizes`` are the sizes the annotations claim."""
    rng = np.random.default_rng(0)
    images = {}
    for view, (w, h) in sizes.items():
        save_image(tmp_path / f"{view}.png", rng.uniform(size=(30, 40, 3)))
        images[view] = ImageInfo(name=view, width=w, height=h, path=f"{view}.png")
    cameras = CameraSet(cameras={view: _camera(40, 30) for view in sizes})
    return Annotations(expression="neutral", images=images, base_dir=tmp_path), cameras


def test_loads_each_annotated_photo_with_its_camera(tmp_path: Path) -> None:
    ann, cams = _scene(tmp_path, {"left": (40, 30), "front": (40, 30)})
    photos = load_photos(ann, cams)
    assert [p.name for p in photos] == ["left", "front"]
    for photo in photos:
        assert photo.camera is cams.cameras[photo.name]
        assert np.array_equal(photo.image, load_image(tmp_path / f"{photo.name}.png"))
    # A plain mapping of cameras works as well as a camera set.
    assert [p.name for p in load_photos(ann, dict(cams.cameras))] == ["left", "front"]


def test_a_size_mismatch_names_the_image_and_its_file(tmp_path: Path) -> None:
    ann, cams = _scene(tmp_path, {"left": (40, 30), "front": (80, 60)})
    with pytest.raises(InputError, match=r"image 'front': front\.png is 40x30 but the annotations say 80x60"):
        load_photos(ann, cams)


def test_a_missing_camera_names_the_image(tmp_path: Path) -> None:
    ann, cams = _scene(tmp_path, {"left": (40, 30), "front": (40, 30)})
    only_left = CameraSet(cameras={"left": cams.cameras["left"]})
    with pytest.raises(InputError, match=r"^cams\.json: no camera for image 'front'$"):
        load_photos(ann, only_left, cameras_where="cams.json")
    with pytest.raises(ProjectError, match=r"^cameras: no camera for image 'front'$"):
        load_photos(ann, only_left, error=ProjectError)


def test_an_image_without_a_file_names_the_annotations(tmp_path: Path) -> None:
    ann, cams = _scene(tmp_path, {"left": (40, 30)})
    no_path = Annotations(expression="neutral", images={"left": ImageInfo(name="left", width=40, height=30)})
    with pytest.raises(ProjectError, match=r"^annotations: image 'left' has no file path$"):
        load_photos(no_path, cams, error=ProjectError)
    with pytest.raises(InputError, match=r"^a/annotations\.json: image 'left' has no file path$"):
        load_photos(no_path, cams, where="a/annotations.json")
    (tmp_path / "left.png").unlink()
    with pytest.raises(InputError, match=r"left\.png: no such image"):
        load_photos(ann, cams)
