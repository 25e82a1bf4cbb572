"""Camera calibration from photographs of a checkerboard, with OpenCV (Zhang 2000).

Each camera's focal length, principal point and radial distortion (k1, k2) come from
``cv2.calibrateCamera`` over every frame where the board was found; when several cameras saw
the same frames (a synchronised rig, frames matched by file name), each camera's pose relative
to the first is then found with ``cv2.stereoCalibrate`` with the intrinsics held fixed.
Tangential distortion and k3 are held at zero: a face rig's lenses rarely need them, and
freeing them from a few frames overfits.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError, InsufficientDataError
from facesynth.lens.calibration import Calibration, Intrinsics
from facesynth.typing import F32

__all__ = ["BOARD_PATTERNS", "CheckerboardResult", "calibrate_checkerboard", "find_board"]

# Inner-corner counts tried when the pattern is not given, most common first.
BOARD_PATTERNS: tuple[tuple[int, int], ...] = (
    (9, 6), (8, 6), (7, 5), (9, 7), (8, 5), (7, 6), (10, 7), (6, 4), (11, 8), (6, 5),
)  # fmt: skip
MIN_FRAMES = 3


@dataclass(frozen=True)
class CheckerboardResult:
    """The calibration and what it was computed from.

    Attributes:
        calibration: intrinsics (and rig poses) per camera.
        pattern: inner corners (columns, rows) of the board.
        frames_used: camera -> names of frames where the board was found.
        per_camera_rms_px: camera -> ``calibrateCamera``'s RMS reprojection error.
        rig_rms_px: camera -> ``stereoCalibrate``'s RMS against the first camera (absent for it).
    """

    calibration: Calibration
    pattern: tuple[int, int]
    frames_used: Mapping[str, tuple[str, ...]]
    per_camera_rms_px: Mapping[str, float]
    rig_rms_px: Mapping[str, float]


def _gray(path: Path) -> NDArray[np.uint8]:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: not a readable image")
    return np.asarray(img, dtype=np.uint8)


def find_board(gray: NDArray[np.uint8], pattern: tuple[int, int]) -> F32 | None:
    """(N, 1, 2) float32 sub-pixel inner corners of the board, or None where it is not seen whole."""
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags=flags)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    return np.asarray(cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit), dtype=np.float32)


def calibrate_checkerboard(
    frames: Mapping[str, Sequence[str | os.PathLike[str]]],
    *,
    pattern: tuple[int, int] | None = None,
    square_size: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> CheckerboardResult:
    """Calibrate each camera from its checkerboard frames, and the rig if frames are shared.

    Args:
        frames: camera name -> image files; frames with the same file name in two cameras are
            taken as simultaneous.
        pattern: inner corners (columns, rows); tried from :data:`BOARD_PATTERNS` when None.
        square_size: the board's square side, in the units the rig poses should have.
        progress: called with the name of each step as it starts (a camera's board search, its
            calibration, its pose in the rig).

    Raises:
        InsufficientDataError: a camera with fewer than 3 frames where the board was found, or
            no pattern found at all.
    """
    import cv2

    if not frames:
        raise InputError("frames: expected at least one camera")
    if not square_size > 0:
        raise InputError(f"square_size: expected a positive length, got {square_size}")
    grays = {cam: {Path(p).name: _gray(Path(p)) for p in paths} for cam, paths in frames.items()}
    if pattern is None:
        first_cam = next(iter(grays))
        for candidate in BOARD_PATTERNS:
            if any(find_board(g, candidate) is not None for g in list(grays[first_cam].values())[:4]):
                pattern = candidate
                break
        else:
            raise InsufficientDataError(
                f"no checkerboard of a known size found in the first frames of {first_cam!r}; "
                "give the inner-corner count (columns, rows)"
            )
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square_size
    corners: dict[str, dict[str, F32]] = {}
    step = progress or (lambda label: None)
    for cam, images in grays.items():
        step(f"{cam}: board")
        found = {name: c for name, g in images.items() if (c := find_board(g, pattern)) is not None}
        if len(found) < MIN_FRAMES:
            raise InsufficientDataError(
                f"camera {cam!r}: the {pattern[0]} x {pattern[1]} board was found in {len(found)} of "
                f"{len(images)} frames; calibration needs at least {MIN_FRAMES}"
            )
        corners[cam] = found
    flags = cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    intr: dict[str, Intrinsics] = {}
    rms: dict[str, float] = {}
    sizes: dict[str, tuple[int, int]] = {}
    for cam, found in corners.items():
        step(f"{cam}: intrinsics")
        h, w = next(iter(grays[cam].values())).shape
        sizes[cam] = (w, h)
        err, K, D, _, _ = cv2.calibrateCamera(
            [obj] * len(found), list(found.values()), (w, h), None, None, flags=flags
        )
        rms[cam] = float(err)
        intr[cam] = Intrinsics(
            width=w, height=h, f=float(K[0, 0]), cx=float(K[0, 2]), cy=float(K[1, 2]),
            distortion=np.asarray(D, dtype=np.float64).ravel()[:5],
        )  # fmt: skip
    names = list(corners)
    rig_rms: dict[str, float] = {}
    base = names[0]
    out = {base: Intrinsics(**{**intr[base].__dict__, "R_cam_rig": np.eye(3), "t_cam_rig": np.zeros(3)})}
    for cam in names[1:]:
        common = sorted(set(corners[cam]) & set(corners[base]))
        if len(common) < MIN_FRAMES:
            out[cam] = intr[cam]
            continue
        step(f"{cam}: rig")
        a, b = intr[base], intr[cam]
        res = cv2.stereoCalibrate(
            [obj] * len(common),
            [corners[base][n] for n in common],
            [corners[cam][n] for n in common],
            a.K, a.distortion, b.K, b.distortion, sizes[cam],
            flags=cv2.CALIB_FIX_INTRINSIC,
        )  # fmt: skip
        rig_rms[cam] = float(res[0])
        R, t = np.asarray(res[5], dtype=np.float64), np.asarray(res[6], dtype=np.float64).ravel()
        out[cam] = Intrinsics(**{**b.__dict__, "R_cam_rig": R, "t_cam_rig": t})
    return CheckerboardResult(
        calibration=Calibration(cameras=out, rms_px=float(np.sqrt(np.mean(np.square(list(rms.values())))))),
        pattern=pattern,
        frames_used={cam: tuple(sorted(found)) for cam, found in corners.items()},
        per_camera_rms_px=rms,
        rig_rms_px=rig_rms,
    )
