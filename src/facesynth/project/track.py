"""``facesynth track``: a video (or a sequence of frames) of a face turned into a take of the
project's rig (:mod:`facesynth.rig.track`), written as a Live Link Face CSV that ``facesynth
export --take`` plays."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.errors import DetectionError, InputError, ProjectError
from facesynth.project.model import load_project
from facesynth.rig import Take, ict_weights_to_arkit, load_rig, write_live_link_csv
from facesynth.rig.arkit import ARKIT_NAMES
from facesynth.rig.io import RIG_FILE
from facesynth.rig.livelink import DEFAULT_FPS
from facesynth.rig.track import RigTracker, TrackOptions
from facesynth.template import load_template
from facesynth.typing import F64

__all__ = ["TrackReport", "head_angles", "read_frames", "track_frames"]

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v")
# Without a known focal length, a frame's is taken as its longer side (a 53-degree field of
# view: a phone's or a webcam's, within the tracker's tolerance of a wrong focal length).
DEFAULT_FOCAL_SHARE = 1.0


@dataclass(frozen=True)
class TrackReport:
    """A tracked take.

    Attributes:
        take: the ARKit weights and head rotations per frame.
        weights: (N, S) the rig's own weights per frame (its names' order).
        rms_px: (N,) each frame's marks' reprojection error (NaN where no face was found).
        lost: frames where no face was found (they keep the last frame's weights).
        seconds_detect, seconds_solve: time spent finding the marks and solving the rig.
    """

    take: Take
    weights: F64
    rms_px: F64
    lost: tuple[int, ...]
    seconds_detect: float
    seconds_solve: float


def _rgb(frame: np.ndarray) -> np.ndarray:
    """(H, W, 3) of a grey (H, W), grey-and-alpha, RGB or RGBA frame."""
    a = np.asarray(frame)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[2] < 3:
        a = np.repeat(a[..., :1], 3, axis=2)
    return a[..., :3]


def read_frames(paths: Sequence[str | os.PathLike[str]]) -> tuple[Iterator[np.ndarray], float | None]:
    """The frames of one video file (and its frame rate) or of image files in the order given
    (no frame rate), one at a time (a long video is never all in memory).

    Raises:
        InputError: no paths, a video among images, a missing file.
    """
    import imageio.v3 as iio

    files = [Path(p) for p in paths]
    if not files:
        raise InputError("frames: expected a video file or image files")
    for f in files:
        if not f.is_file():
            raise InputError(f"frames: {f} is not a file")
    if len(files) == 1 and files[0].suffix.lower() in VIDEO_SUFFIXES:
        fps = float(iio.immeta(files[0]).get("fps") or 0.0) or None
        return (_rgb(f) for f in iio.imiter(files[0])), fps
    if any(f.suffix.lower() in VIDEO_SUFFIXES for f in files):
        raise InputError("frames: give one video file, or image files, not both")
    return (_rgb(iio.imread(f)) for f in files), None


def head_angles(R: F64) -> tuple[float, float, float]:
    """(yaw, pitch, roll) radians of a head rotation in the rig's frame, in facesynth's head
    pose convention (``R = R_y(yaw) R_x(-pitch) R_z(roll)``,
    :func:`facesynth.expression.head_pose_rotation`)."""
    pitch = float(np.arcsin(np.clip(R[1, 2], -1.0, 1.0)))
    yaw = float(np.arctan2(R[0, 2], R[2, 2]))
    roll = float(np.arctan2(R[1, 0], R[1, 1]))
    return yaw, pitch, roll


def track_frames(
    root: str | os.PathLike[str],
    frames: Iterable[np.ndarray],
    *,
    fps: float,
    focal_px: float | None = None,
    calibrate_frame: int = 0,
    options: TrackOptions | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> TrackReport:
    """Track ``frames`` with the rig of the project at ``root``.

    Args:
        frames: (H, W, 3) images of one size, in order (an iterator is read once).
        fps: the frames' rate (the take's times).
        focal_px: the camera's focal length in pixels (default: the frames' longer side).
        calibrate_frame: the frame of a relaxed face that calibrates the neutral.
        progress: called as ``progress(label, done, total)`` (while the marks are found, the
            total is the frames read so far).
    Raises:
        ProjectError: no rig (run facesynth rig).
        InputError: no frames, frames of different sizes, no face in the calibration frame.
    """
    from facesynth.landmarks import detect_landmarks

    project = load_project(root)
    if not (project.files.rig / RIG_FILE).is_file():
        raise ProjectError(f"{project.root}: no rig yet (run facesynth rig first)")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps: expected a positive frame rate, got {fps!r}")
    if focal_px is not None and not (np.isfinite(focal_px) and focal_px > 0):
        raise InputError(f"focal_px: expected a positive number of pixels, got {focal_px!r}")
    rig = load_rig(project.files.rig)
    template = load_template()
    model = project.settings.resolved_landmark_model
    t_detect = t_solve = 0.0
    # Only the marks are kept: the frames stream through the detector.
    marks: list[F64 | None] = []
    size: tuple[int, int] | None = None
    for k, frame in enumerate(frames):
        if size is None:
            size = (int(frame.shape[0]), int(frame.shape[1]))
        elif frame.shape[:2] != size:
            raise InputError(
                f"frames: frame {k} is {frame.shape[1]}x{frame.shape[0]}, the first {size[1]}x{size[0]}"
            )
        t0 = time.perf_counter()
        try:
            marks.append(detect_landmarks(frame, name=f"frame {k}", model=model).points)
        except DetectionError:
            marks.append(None)
        t_detect += time.perf_counter() - t0
        if progress is not None:
            progress("finding the marks", k + 1, k + 1)
    if size is None:
        raise InputError("frames: none to track")
    n = len(marks)
    if not 0 <= calibrate_frame < n:
        raise InputError(f"calibrate_frame: expected 0..{n - 1}, got {calibrate_frame}")
    h, w = size
    f = float(focal_px) if focal_px is not None else DEFAULT_FOCAL_SHARE * max(w, h)
    camera = Camera(R=np.eye(3), t=np.zeros(3), f=f, cx=0.5 * w, cy=0.5 * h, width=w, height=h)
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    tracker = RigTracker(rig, ids, camera, options or TrackOptions())
    calib = marks[calibrate_frame]
    if calib is None:
        raise InputError(f"calibrate_frame: no face found in frame {calibrate_frame}")
    tracker.calibrate(calib)
    W = np.zeros((n, len(rig.names)))
    rot = np.zeros((n, 9))
    rms = np.full(n, np.nan)
    lost = []
    last_w = np.zeros(len(rig.names))
    last_rot = np.zeros(9)
    fits = {}
    for k, pts in enumerate(marks):
        t0 = time.perf_counter()
        if pts is not None:
            fits[k] = tracker.fit(pts)
        t_solve += time.perf_counter() - t0
        if progress is not None:
            progress("solving the rig", k + 1, n)
    calib_R = fits[calibrate_frame].R
    for k in range(n):
        fit = fits.get(k)
        if fit is None:
            lost.append(k)
            W[k], rot[k] = last_w, last_rot
            continue
        W[k] = fit.weights
        rms[k] = fit.rms_px
        yaw, pitch, roll = head_angles(calib_R.T @ fit.R)
        gaze = rig.gaze_deg(fit.weights)
        ly, lp = np.radians(gaze["eye_left"])
        ry, rp = np.radians(gaze["eye_right"])
        rot[k] = [yaw, pitch, roll, ly, lp, 0.0, ry, rp, 0.0]
        last_w, last_rot = W[k], rot[k]
    arkit = np.array(
        [[ict_weights_to_arkit(dict(zip(rig.names, row, strict=True)))[a] for a in ARKIT_NAMES] for row in W]
    )
    # The samples at the frames' rate; the timecodes count at Live Link Face's 60 (what
    # `export --take` and the app's tools read them at).
    take = Take(times_s=np.arange(n) / fps, weights=np.clip(arkit, 0.0, 1.0), rotations=rot, fps=DEFAULT_FPS)
    return TrackReport(take, W, rms, tuple(lost), t_detect, t_solve)


def write_take(path: str | os.PathLike[str], report: TrackReport) -> None:
    """Write the take as a Live Link Face CSV (``.csv``)."""
    if Path(path).suffix.lower() != ".csv":
        raise InputError(f"output: expected a .csv file (Live Link Face's take), got {Path(path).name!r}")
    write_live_link_csv(path, report.take)
