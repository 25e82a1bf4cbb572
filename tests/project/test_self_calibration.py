"""Self-calibration on the UTwente rig: focal lengths and distortion from the photographs
themselves, against the checkerboard's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from facesynth.camera_file import load_cameras
from facesynth.errors import ProjectError
from facesynth.lens import calibrate_checkerboard
from facesynth.paths import data_root
from facesynth.project import (
    BuildSettings,
    add_photos,
    build_project,
    init_project,
    load_project,
    self_calibrate,
    set_calibration,
)

pytestmark = pytest.mark.slow

UTWENTE = data_root() / "data" / "utwente-3cam"
VIEWS = ("left", "middle", "right")
# Issue 13's target for the focal lengths against the checkerboard (measured: 8-10 % with two
# expressions and five; 19-21 % without the distortion estimated).
MAX_FOCAL_ERR = 0.15


def test_the_rig_is_calibrated_from_its_photographs(tmp_path: Path) -> None:
    frames = {cam: sorted((UTWENTE / "calibration1" / cam).glob("*.jpg")) for cam in VIEWS}
    board = calibrate_checkerboard(frames).calibration
    root = tmp_path / "p"
    init_project(root, subject="subject1", settings=BuildSettings(camera_model="fixed-rig"))
    for expr in ("neutral", "smile"):
        add_photos(root, expr, [UTWENTE / "subject1" / expr / f"{v}.jpg" for v in VIEWS])
    assert build_project(root, until="pose").ok
    uncalibrated = load_cameras(root / "expressions" / "neutral" / "cameras.json").cameras

    found = self_calibrate(root)
    for v in VIEWS:
        intr, truth = found.calibration.cameras[v], board.cameras[v]
        assert abs(intr.f / truth.f - 1.0) < MAX_FOCAL_ERR, (v, intr.f, truth.f)
        assert abs(intr.f / truth.f - 1.0) < abs(uncalibrated[v].f / truth.f - 1.0)  # nearer than without
        assert intr.distortion[0] < -0.03  # barrel, as the checkerboard says (-0.15 .. -0.21)
        assert (intr.width, intr.height) == (truth.width, truth.height)
    assert min(found.tracks.values()) > 300
    assert found.calibration.rms_px is not None
    assert found.calibration.rms_px < 1.0

    set_calibration(root, found.calibration)
    assert load_project(root).calibration == "calibration.json"
    assert build_project(root, until="pose").ok
    cams = load_cameras(root / "expressions" / "smile" / "cameras.json").cameras
    for v in VIEWS:
        assert cams[v].f == pytest.approx(found.calibration.cameras[v].f)
    assert (root / "expressions" / "smile" / "undistorted" / "left.png").is_file()
    build = json.loads((root / "expressions" / "smile" / "build.json").read_text())
    assert "pose" in build["stages"]
    with pytest.raises(ProjectError, match="calibrated already"):
        self_calibrate(root)


def test_an_unbuilt_project_is_refused(tmp_path: Path) -> None:
    root = tmp_path / "p"
    init_project(root, subject="s")
    add_photos(root, "neutral", [UTWENTE / "subject1" / "neutral" / f"{v}.jpg" for v in VIEWS])
    with pytest.raises(ProjectError, match="pose stage has not run"):
        self_calibrate(root)
    with pytest.raises(ProjectError, match="no expression"):
        self_calibrate(root, expressions=["smirk"])
