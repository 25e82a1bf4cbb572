"""``facesynth track``: a video (or a sequence of frames) of a face turned into a take of the
project's rig (:mod:`facesynth.rig.track`), written as a Live Link Face CSV that ``facesynth
export --take`` plays."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.errors import DetectionError, InputError, ProjectError
from facesynth.project.model import load_project
from facesynth.rig import Take, ict_weights_to_arkit, load_rig, write_live_link_csv
from facesynth.rig.arkit import ARKIT_NAMES
from facesynth.rig.io import RIG_FILE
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


def read_frames(paths: Sequence[str | os.PathLike[str]]) -> tuple[list[np.ndarray], float | None]:
    """The frames of one video file (and its frame rate) or of image files in the order given
    (no frame rate).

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
        meta = iio.immeta(files[0])
        fps = float(meta.get("fps") or 0.0) or None
        return [np.asarray(f)[..., :3] for f in iio.imiter(files[0])], fps
    if any(f.suffix.lower() in VIDEO_SUFFIXES for f in files):
        raise InputError("frames: give one video file, or image files, not both")
    return [np.asarray(iio.imread(f))[..., :3] for f in files], None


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
    frames: Sequence[np.ndarray],
    *,
    fps: float,
    focal_px: float | None = None,
    calibrate_frame: int = 0,
    options: TrackOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TrackReport:
    """Track ``frames`` with the rig of the project at ``root``.

    Args:
        fps: the frames' rate (the take's times).
        focal_px: the camera's focal length in pixels (default: the frames' longer side).
        calibrate_frame: the frame of a relaxed face that calibrates the neutral.
    Raises:
        ProjectError: no rig (run facesynth rig).
        InputError: no frames, frames of different sizes, no face in the calibration frame.
    """
    from facesynth.landmarks import detect_landmarks

    project = load_project(root)
    if not (project.files.rig / RIG_FILE).is_file():
        raise ProjectError(f"{project.root}: no rig yet (run facesynth rig first)")
    if not frames:
        raise InputError("frames: none to track")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps: expected a positive frame rate, got {fps!r}")
    h, w = frames[0].shape[:2]
    if any(f.shape[:2] != (h, w) for f in frames):
        raise InputError("frames: expected frames of one size")
    if not 0 <= calibrate_frame < len(frames):
        raise InputError(f"calibrate_frame: expected 0..{len(frames) - 1}, got {calibrate_frame}")
    rig = load_rig(project.files.rig)
    template = load_template()
    f = float(focal_px) if focal_px is not None else DEFAULT_FOCAL_SHARE * max(w, h)
    camera = Camera(R=np.eye(3), t=np.zeros(3), f=f, cx=0.5 * w, cy=0.5 * h, width=w, height=h)
    tracker = RigTracker(
        rig, np.asarray(template.landmarks68, dtype=np.int64), camera, options or TrackOptions()
    )
    model = project.settings.resolved_landmark_model
    t_detect = t_solve = 0.0
    marks: list[F64 | None] = []
    for k, frame in enumerate(frames):
        t0 = time.perf_counter()
        try:
            marks.append(detect_landmarks(frame, name=f"frame {k}", model=model).points)
        except DetectionError:
            marks.append(None)
        t_detect += time.perf_counter() - t0
    calib = marks[calibrate_frame]
    if calib is None:
        raise InputError(f"calibrate_frame: no face found in frame {calibrate_frame}")
    tracker.calibrate(calib)
    W = np.zeros((len(frames), len(rig.names)))
    rot = np.zeros((len(frames), 9))
    rms = np.full(len(frames), np.nan)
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
            progress(k + 1, len(frames))
    calib_R = fits[calibrate_frame].R
    for k in range(len(frames)):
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
        [[ict_weights_to_arkit(dict(zip(rig.names, row, strict=True)))[n] for n in ARKIT_NAMES] for row in W]
    )
    take = Take(
        times_s=np.arange(len(frames)) / fps, weights=np.clip(arkit, 0.0, 1.0), rotations=rot, fps=fps
    )
    return TrackReport(take, W, rms, tuple(lost), t_detect, t_solve)


def write_take(path: str | os.PathLike[str], report: TrackReport) -> None:
    """Write the take as a Live Link Face CSV (``.csv``)."""
    if Path(path).suffix.lower() != ".csv":
        raise InputError(f"output: expected a .csv file (Live Link Face's take), got {Path(path).name!r}")
    write_live_link_csv(path, report.take)
