"""The real-photograph solver (facesynth.pose.photos): several starts, outliers dropped, hints."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.errors import InputError, InsufficientDataError
from facesynth.images import exif_focal_px
from facesynth.pose import (
    PhotoPoseOptions,
    PoseResult,
    drop_outliers,
    hint_from_landmarks,
    recover_photo_pose,
    recover_pose,
)
from facesynth.pose.resection import resect_cameras
from facesynth.synth import SyntheticScene, make_scene
from facesynth.template import Template


def _scene(seed: int = 0) -> SyntheticScene:
    return make_scene(seed, n_cameras=3, landmarks="ibug68", azimuth_range=(-30.0, 30.0))


def _start(
    label: str, ann: Annotations, template: Template, known: dict[str, float] | None
) -> dict[str, Camera] | None:
    """The starting cameras a start label names."""
    if label == "view hints":
        return None
    if label == "resection":
        assert known is not None
        return resect_cameras(ann, template.vertices, known)
    factor = float(label.removeprefix("resection, f = ").removesuffix(" x image size"))
    return resect_cameras(
        ann, template.vertices, {v: factor * max(i.width, i.height) for v, i in ann.images.items()}
    )


def _assert_same(a: PoseResult, b: PoseResult) -> None:
    assert a.rms_px == b.rms_px
    assert list(a.cameras) == list(b.cameras)
    for name, cam in a.cameras.items():
        assert np.array_equal(cam.R, b.cameras[name].R)
        assert np.array_equal(cam.t, b.cameras[name].t)
        assert cam.f == b.cameras[name].f
    assert all(np.array_equal(p, b.points[v]) for v, p in a.points.items())


@pytest.mark.parametrize("mode", ["per-camera", "fixed"])
def test_the_kept_start_is_recover_pose_with_the_build_settings(template: Template, mode: str) -> None:
    scene = _scene()
    known = {n: c.f for n, c in scene.truth.cameras.items()} if mode == "fixed" else None
    options = PhotoPoseOptions(focal_mode=mode, known_focal_px=known)  # type: ignore[arg-type]
    result = recover_photo_pose(scene.annotations, template, options)
    direct = recover_pose(
        scene.annotations,
        template,
        focal_mode=mode,  # type: ignore[arg-type]
        known_focal_px=known,
        start_cameras=_start(result.start, scene.annotations, template, known),
        loss="huber",
        loss_scale_px=2.0,
        max_rms_px=20.0,
        shape_sigma=1.0 if known else 0.5,
    )
    _assert_same(result.first, direct)
    assert result.pose.ok
    assert result.pose.rms_px < 1.0
    marks = sum(len(p.at) for p in result.annotations.points_for("pose"))
    assert marks == sum(len(p.at) for p in scene.annotations.points_for("pose")) - result.dropped


def test_marks_planted_far_off_are_dropped_and_counted(template: Template) -> None:
    scene = _scene(1)
    points = list(scene.annotations.points)
    planted = []
    for i in (3, 20, 40):
        p = points[i]
        view = sorted(p.at)[0]
        points[i] = dataclasses.replace(p, at={**p.at, view: p.at[view] + 40.0})
        planted.append((p.vertex, view))
    ann = dataclasses.replace(scene.annotations, points=tuple(points))
    result = recover_photo_pose(ann, template, PhotoPoseOptions())
    assert result.dropped >= len(planted)
    kept = {(p.vertex, v) for p in result.annotations.points_for("pose") for v in p.at}
    assert not kept & set(planted)
    assert sum(len(p.at) for p in ann.points_for("pose")) - len(kept) == result.dropped
    # Without the stray marks the solution reprojects the rest better than the first one did.
    assert result.pose.rms_px < result.first.rms_px


def test_drop_outliers_uses_a_robust_limit(template: Template) -> None:
    scene = _scene(2)
    first = recover_photo_pose(scene.annotations, template).first
    drop = drop_outliers(scene.annotations, first.cameras, first.points)
    assert drop.limit_px >= 3.0
    strict = drop_outliers(scene.annotations, first.cameras, first.points, min_px=0.0, median_factor=1.0)
    assert strict.dropped > drop.dropped
    assert strict.limit_px < drop.limit_px


def test_no_start_succeeding_raises_the_typed_error(template: Template) -> None:
    scene = make_scene(0)
    rng = np.random.default_rng(0)
    # Marks scattered at random over the images: no camera explains them.
    points = tuple(
        dataclasses.replace(p, at={v: rng.uniform(0.0, 1024.0, size=2) for v in p.at})
        for p in scene.annotations.points
    )
    ann = dataclasses.replace(scene.annotations, points=points)
    with pytest.raises(InsufficientDataError, match="pose recovery failed from every start"):
        recover_photo_pose(ann, template)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("loss_scale_px", 0.0),
        ("max_rms_px", -1.0),
        ("shape_sigma_cm", float("nan")),
        ("start_focal_factors", ()),
    ],
)
def test_bad_options_name_the_field(field: str, value: object) -> None:
    with pytest.raises(InputError, match=field):
        PhotoPoseOptions(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="focal_mode"):
        PhotoPoseOptions(focal_mode="guess")  # type: ignore[arg-type]


def test_hint_from_landmarks_finds_the_view_direction(template: Template) -> None:
    scene = _scene()
    ids = template.landmarks68
    centre = np.mean([scene.truth.points[int(v)] for v in ids], axis=0)
    for name, cam in scene.truth.cameras.items():
        pixels = np.array([cam.project(scene.truth.points[int(v)][None])[0] for v in ids])
        az, el = hint_from_landmarks(pixels, template, cam.width, cam.height, cam.f)
        d = (cam.centre - centre) / np.linalg.norm(cam.centre - centre)
        # The template is not the person: a rough direction, as §2.1 starts from.
        assert abs(az - np.degrees(np.arctan2(d[0], d[2]))) < 3.0, name
        assert abs(el - np.degrees(np.arcsin(d[1]))) < 3.0, name
    # No finite points: no resection, the neutral hint.
    assert hint_from_landmarks(np.full((68, 2), np.nan), template, 1024, 1024) == (0.0, 0.0)


def _photo(path: Path, focal_35mm: int | None) -> Path:
    """A small photograph, with a 35 mm-equivalent focal length in its EXIF when given."""
    exif = Image.Exif()
    if focal_35mm is not None:
        exif.get_ifd(0x8769)[0xA405] = focal_35mm
    Image.fromarray(np.zeros((30, 40, 3), np.uint8)).save(path, exif=exif)
    return path


def test_options_for_photos_take_the_exif_focal_lengths_of_the_files_there(tmp_path: Path) -> None:
    photos = {
        "left": _photo(tmp_path / "left.jpg", 50),
        "front": _photo(tmp_path / "front.jpg", None),  # no focal length in its EXIF
        "right": tmp_path / "gone.jpg",  # not there: skipped, not an error
        "top": None,  # no file at all
    }
    options = PhotoPoseOptions.for_photos("shared", None, photos)
    assert options == PhotoPoseOptions(
        focal_mode="shared", exif_focal_px={"left": exif_focal_px(photos["left"])}
    )
    assert options.exif_focal_px is not None
    assert options.exif_focal_px["left"] > 0
    # None found: no prior (not an empty one).
    assert PhotoPoseOptions.for_photos("per-camera", None, {"front": photos["front"]}) == PhotoPoseOptions()


def test_options_for_photos_hold_known_focal_lengths_fixed(tmp_path: Path) -> None:
    photos = {"left": _photo(tmp_path / "left.jpg", 50)}
    options = PhotoPoseOptions.for_photos("per-camera", {"left": 900.0}, photos)
    # A calibration: the focal lengths are held, and EXIF, a weaker guess, is not read.
    assert options == PhotoPoseOptions(focal_mode="fixed", known_focal_px={"left": 900.0})


@pytest.mark.parametrize("mode", ["per-camera", "fixed"])
def test_the_camera_set_carries_the_focal_spread_only_when_it_was_solved(
    template: Template, mode: str
) -> None:
    scene = _scene()
    known = {n: c.f for n, c in scene.truth.cameras.items()} if mode == "fixed" else None
    solved = recover_photo_pose(
        scene.annotations, template, PhotoPoseOptions.for_photos("per-camera", known, {})
    )
    assert solved.focal_known is (known is not None)
    # What the build's pose stage wrote before it asked the result (cameras.json, byte for byte).
    before = solved.pose.to_camera_set()
    std = {v: float(x) for v, x in solved.pose.focal_std_px.items() if np.isfinite(x)}
    if std and known is None:
        before = dataclasses.replace(before, extra={**before.extra, "focal_std_px": std})
    assert json.dumps(solved.to_camera_set().to_json()) == json.dumps(before.to_json())
    if known is None:
        assert std
        assert solved.focal_std_px == std
        assert "focal_std_px" in solved.to_camera_set().extra
    else:
        assert solved.focal_std_px == {}
        assert "focal_std_px" not in solved.to_camera_set().extra
