"""Lens calibration: checkerboards of the UTwente rig, undistortion, the calibration file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import FormatError, InputError, InsufficientDataError
from facesynth.lens import (
    Calibration,
    Intrinsics,
    calibrate_checkerboard,
    load_calibration,
    save_calibration,
    undistort_image,
    undistort_points,
)
from facesynth.paths import data_root
from facesynth.rotation import rotation_angle_deg

CAL = data_root() / "data" / "utwente-3cam" / "calibration1"


STEPS: list[str] = []


@pytest.fixture(scope="module")
def rig() -> Calibration:
    frames = {cam: sorted((CAL / cam).glob("*.jpg")) for cam in ("middle", "left", "right")}
    return calibrate_checkerboard(frames, square_size=1.0, progress=STEPS.append).calibration


def test_progress_names_every_step(rig: Calibration) -> None:
    """What `facesynth calibrate`'s progress bar shows: each camera's board search and
    intrinsics, then each other camera's pose in the rig, in that order."""
    boards = [f"{c}: board" for c in ("middle", "left", "right")]
    intrinsics = [f"{c}: intrinsics" for c in ("middle", "left", "right")]
    assert [*boards, *intrinsics, "left: rig", "right: rig"] == STEPS


def test_rig_matches_the_dataset_description(rig: Calibration) -> None:
    """DESIGN.md: focal length about 1550 px, k1 about -0.2, side cameras about 20 deg off."""
    for intr in rig.cameras.values():
        assert intr.f == pytest.approx(1550, rel=0.02)
        assert -0.25 < intr.distortion[0] < -0.1
    for side in ("left", "right"):
        R = rig.cameras[side].R_cam_rig
        assert R is not None
        assert 18.0 < float(rotation_angle_deg(R, np.eye(3))) < 22.0
    assert rig.rms_px is not None
    assert rig.rms_px < 0.3


def test_calibration_file_round_trip(tmp_path: Path, rig: Calibration) -> None:
    path = tmp_path / "calibration.json"
    save_calibration(path, rig)
    back = load_calibration(path)
    for name, intr in rig.cameras.items():
        np.testing.assert_allclose(back.cameras[name].distortion, intr.distortion)
        assert back.cameras[name].f == intr.f
    doc = json.loads(path.read_text())
    doc["format"] = "facesynth/calibration@2"
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="unsupported version"):
        load_calibration(path)
    doc["format"] = "facesynth/calibration@1"
    del doc["cameras"]["left"]["f"]
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"cameras\.left: missing field 'f'"):
        load_calibration(path)


def test_undistortion_straightens_points_and_images_alike() -> None:
    intr = Intrinsics(
        width=200, height=160, f=180.0, cx=104.0, cy=77.0, distortion=np.array([-0.2, 0.05, 0, 0, 0])
    )
    import cv2

    # A distorted photograph of a dot at a known ideal position.
    ideal = np.array([[150.0, 40.0]])
    norm = (ideal - [(200 - 1) / 2, (160 - 1) / 2]) / intr.f
    dist_xy = cv2.projectPoints(
        np.array([[norm[0, 0], norm[0, 1], 1.0]]), np.zeros(3), np.zeros(3), intr.K, intr.distortion
    )[0].reshape(2)
    np.testing.assert_allclose(undistort_points(dist_xy[None], intr), ideal, atol=1e-3)
    yy, xx = np.mgrid[0:160, 0:200]
    dot = np.exp(-((xx - dist_xy[0]) ** 2 + (yy - dist_xy[1]) ** 2) / 4.0).astype(np.float32)
    out = undistort_image(np.repeat(dot[:, :, None], 3, axis=2), intr)[:, :, 0]
    peak = np.array(np.unravel_index(np.argmax(out), out.shape))[::-1]
    assert np.linalg.norm(peak - ideal[0]) <= 1.0
    with pytest.raises(InputError, match="200 x 160"):
        undistort_image(np.zeros((10, 10, 3), np.float32), intr)


def test_bad_intrinsics_and_too_few_frames(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="focal"):
        Intrinsics(width=10, height=10, f=-1.0, cx=5, cy=5)
    with pytest.raises(InputError, match="distortion"):
        Intrinsics(width=10, height=10, f=1.0, cx=5, cy=5, distortion=np.zeros(3))
    frames = {"middle": sorted((CAL / "middle").glob("*.jpg"))[:2]}
    with pytest.raises(InsufficientDataError, match="at least 3"):
        calibrate_checkerboard(frames, pattern=(9, 6))
