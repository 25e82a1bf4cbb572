"""``facesynth track``: a video (or a sequence of frames) of a face turned into a take of the
project's rig (:mod:`facesynth.rig.track`), written as a Live Link Face CSV that ``facesynth
export --take`` plays."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import DetectionError, InputError, ProjectError
from facesynth.images import unit_range
from facesynth.project.model import load_project
from facesynth.rig import Take, ict_weights_to_arkit, load_rig, write_live_link_csv
from facesynth.rig.arkit import ARKIT_NAMES
from facesynth.rig.io import RIG_FILE, load_current_rig
from facesynth.rig.livelink import DEFAULT_FPS
from facesynth.rig.model import PersonalRig
from facesynth.rig.photometric import SurfaceSamples
from facesynth.rig.track import FrameFit, RigTracker, TrackOptions, place_cameras
from facesynth.template import Template, load_template
from facesynth.typing import F64

__all__ = ["TrackReport", "head_angles", "read_frames", "side_by_side", "track_frames", "write_take"]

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
        rms_px: (N,) each frame's marks' reprojection error over its views (NaN where no view
            found a face).
        view_rms_px: (N, C) each view's.
        lost: frames where no view found a face (they keep the last frame's weights and pose).
        cameras: (C,) the views' cameras, placed at the calibration frame (the rig's frame
            there is theirs).
        head_R: (N, 3, 3) the head's rotation per frame (rig frame to the cameras' frame).
        head_t: (N, 3) its translation (cm).
        seconds_detect, seconds_solve: time spent finding the marks and solving the rig.
    """

    take: Take
    weights: F64
    rms_px: F64
    view_rms_px: F64
    lost: tuple[int, ...]
    cameras: tuple[Camera, ...]
    head_R: F64
    head_t: F64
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
    views: Sequence[Iterable[np.ndarray]],
    *,
    fps: float,
    focal_px: float | None = None,
    cameras: Sequence[Camera] | None = None,
    calibrate_frame: int = 0,
    options: TrackOptions | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> TrackReport:
    """Track the synchronised ``views`` (one or more) with the rig of the project at ``root``.

    Args:
        views: per view, its frames ((H, W, 3) images of one size, in order; an iterator is
            read once, the views side by side, never all in memory: with the photometric
            refinement the frames before the calibration frame wait in memory until it comes);
            frame k of every view is one instant.
        fps: the frames' rate (the take's times).
        focal_px: the cameras' focal length in pixels (default: each view's longer side).
        cameras: per view, a camera whose intrinsics (focal length, principal point) are the
            view's, e.g. from a build of the same cameras (``cameras.json``); their placement
            is found at the calibration frame all the same. Overrides ``focal_px``. With
            nersemble-074's three views the build's focal length (919 px) against the
            default guess (358) takes jawOpen's correlation with the mouth's opening from
            0.78 to 0.95 on the actor's own rig (``benchmarks/accuracy_track.py``).
        calibrate_frame: the frame of a relaxed face that calibrates the neutral and places the
            views' cameras (every view must find the face there).
        progress: called as ``progress("tracking", done, total)`` per frame read (the total
            is the frames read so far; the frames before the calibration frame are solved when
            it comes).
    Raises:
        ProjectError: no rig (run facesynth rig).
        InputError: no views or frames, views of different lengths, frames of different sizes
            in one view, no face in the calibration frame.
    """
    from facesynth.landmarks import detect_landmarks

    project = load_project(root)
    if not (project.files.rig / RIG_FILE).is_file():
        raise ProjectError(f"{project.root}: no rig yet (run facesynth rig first)")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps: expected a positive frame rate, got {fps!r}")
    if focal_px is not None and not (np.isfinite(focal_px) and focal_px > 0):
        raise InputError(f"focal_px: expected a positive number of pixels, got {focal_px!r}")
    if not views:
        raise InputError("views: expected the frames of one view or more")
    if not (isinstance(calibrate_frame, (int, np.integer)) and calibrate_frame >= 0):
        raise InputError(f"calibrate_frame: expected a frame number (0 or more), got {calibrate_frame!r}")
    if cameras is not None and (
        len(cameras) != len(views) or not all(isinstance(c, Camera) for c in cameras)
    ):
        raise InputError(f"cameras: expected one Camera per view ({len(views)}), got {len(cameras)} items")
    rig = load_rig(project.files.rig)
    template = load_template()
    model = project.settings.resolved_landmark_model
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    C = len(views)
    opts = options or TrackOptions()
    t_detect = t_solve = 0.0
    # The frames stream: each is solved once the calibration frame has been seen (the ones
    # before it wait, with their images only when the photometric refinement needs them).
    marks: list[F64] = []
    sizes: list[tuple[int, int] | None] = [None] * C
    iterators = [iter(v) for v in views]
    waiting: list[tuple[int, F64, list[np.ndarray] | None]] = []
    tracker: RigTracker | None = None
    placed: list[Camera] = []
    fits: dict[int, FrameFit] = {}

    def solve(k: int, at: F64, images: list[np.ndarray] | None) -> None:
        nonlocal t_solve
        assert tracker is not None
        t0 = time.perf_counter()
        if np.isfinite(at).all(axis=2).sum() >= 6:
            seen = (
                None
                if images is None
                else [im if np.isfinite(at[v]).all() else None for v, im in enumerate(images)]
            )
            fits[k] = tracker.fit(at, seen)
        t_solve += time.perf_counter() - t0

    k = 0
    while True:
        frames = [next(it, None) for it in iterators]
        if all(f is None for f in frames):
            break
        if any(f is None for f in frames):
            ended = [v for v, f in enumerate(frames) if f is None]
            raise InputError(f"views: view {ended[0]} ends at frame {k}, another goes on")
        at = np.full((C, len(ids), 2), np.nan)
        for v, frame in enumerate(frames):
            assert frame is not None
            size = sizes[v]
            if size is None:
                sizes[v] = (int(frame.shape[0]), int(frame.shape[1]))
            elif frame.shape[:2] != size:
                raise InputError(
                    f"frames: view {v}'s frame {k} is {frame.shape[1]}x{frame.shape[0]}, its first "
                    f"{size[1]}x{size[0]}"
                )
            t0 = time.perf_counter()
            with contextlib.suppress(DetectionError):  # a view without the face: NaN marks
                at[v] = detect_landmarks(frame, name=f"view {v} frame {k}", model=model).points
            t_detect += time.perf_counter() - t0
        marks.append(at)
        images = [np.asarray(f) for f in frames] if opts.photometric is not None else None
        if tracker is None:
            waiting.append((k, at, images))
            if k == calibrate_frame:
                placed, tracker = _start_tracker(
                    rig, ids, template, sizes, cameras, focal_px, opts, at, images, k
                )
                for j, pts, ims in waiting:
                    solve(j, pts, ims)
                waiting = []
        else:
            solve(k, at, images)
        k += 1
        if progress is not None:
            progress("tracking", k, k)
    n = len(marks)
    if n == 0:
        raise InputError("frames: none to track")
    if tracker is None:
        raise InputError(f"calibrate_frame: expected 0..{n - 1}, got {calibrate_frame}")
    S = len(rig.names)
    W = np.zeros((n, S))
    rot = np.zeros((n, 9))
    rms = np.full(n, np.nan)
    view_rms = np.full((n, C), np.nan)
    head_R = np.repeat(np.eye(3)[None], n, axis=0)
    head_t = np.zeros((n, 3))
    lost = []
    calib_R = fits[calibrate_frame].R
    prev = calibrate_frame  # a lost frame holds the last found one's (before any, the calibration's)
    for k in range(n):
        fit = fits.get(k)
        if fit is None:
            lost.append(k)
            continue
        W[k] = fit.weights
        rms[k] = fit.rms_px
        view_rms[k] = fit.view_rms_px
        head_R[k], head_t[k] = fit.R, fit.t
        yaw, pitch, roll = head_angles(calib_R.T @ fit.R)
        gaze = rig.gaze_deg(fit.weights)
        ly, lp = np.radians(gaze["eye_left"])
        ry, rp = np.radians(gaze["eye_right"])
        rot[k] = [yaw, pitch, roll, ly, lp, 0.0, ry, rp, 0.0]
    for k in range(n):
        if k in fits:
            prev = k
        else:
            W[k], rot[k], head_R[k], head_t[k] = W[prev], rot[prev], head_R[prev], head_t[prev]
    arkit = np.array(
        [[ict_weights_to_arkit(dict(zip(rig.names, row, strict=True)))[a] for a in ARKIT_NAMES] for row in W]
    )
    # The samples at the frames' rate; the timecodes count at Live Link Face's 60 (what
    # `export --take` and the app's tools read them at).
    take = Take(times_s=np.arange(n) / fps, weights=np.clip(arkit, 0.0, 1.0), rotations=rot, fps=DEFAULT_FPS)
    return TrackReport(take, W, rms, view_rms, tuple(lost), tuple(placed), head_R, head_t, t_detect, t_solve)


def _start_tracker(
    rig: PersonalRig,
    ids: NDArray[np.int64],
    template: Template,
    sizes: Sequence[tuple[int, int] | None],
    cameras: Sequence[Camera] | None,
    focal_px: float | None,
    options: TrackOptions,
    calib: F64,
    images: list[np.ndarray] | None,
    k: int,
) -> tuple[list[Camera], RigTracker]:
    """The views' cameras placed at the calibration frame ``k`` (marks ``calib`` (C, L, 2)) and a
    tracker calibrated there."""
    missing = [v for v in range(len(sizes)) if not np.isfinite(calib[v]).all()]
    if missing:
        raise InputError(f"calibrate_frame: no face found in frame {k} of view {missing[0]}")
    intrinsics = []
    for v, size in enumerate(sizes):
        assert size is not None
        h, w = size
        if cameras is not None:
            given = cameras[v]
            if (given.height, given.width) != (h, w):
                raise InputError(
                    f"cameras: view {v}'s camera is {given.width}x{given.height}, its frames {w}x{h}"
                )
            intrinsics.append(given.replace(R=np.eye(3), t=np.zeros(3)))
            continue
        f = float(focal_px) if focal_px is not None else DEFAULT_FOCAL_SHARE * max(w, h)
        intrinsics.append(Camera(R=np.eye(3), t=np.zeros(3), f=f, cx=0.5 * w, cy=0.5 * h, width=w, height=h))
    placed = place_cameras(rig, ids, intrinsics, calib)
    surface = None
    if options.photometric is not None:
        surface = SurfaceSamples.draw(
            rig, template.triangles, template.region("narrow_face"), options.photometric.samples
        )
    tracker = RigTracker(rig, ids, placed, options, surface=surface)
    tracker.calibrate(calib, images)
    return placed, tracker


def side_by_side(
    root: str | os.PathLike[str],
    report: TrackReport,
    views: Sequence[Iterable[np.ndarray]],
    *,
    supersample: int = 1,
) -> Iterator[F64]:
    """Frames of the tracked take beside the input: per frame, one row per view, the view's
    frame on the left and the project's person on the right (their rig posed by the take's
    weights and head pose, seen by the view's camera, with expression-dependent textures,
    :func:`facesynth.rig.render.render_rig`). ``views`` are the frames that were tracked, read
    again (an iterator is read once).

    Raises:
        ProjectError: no subject or rig in the project.
        InputError: a different number of views or frames than the report's.
    """
    from facesynth.expression.io import load_subject
    from facesynth.render import TexturedMesh
    from facesynth.rig.render import render_rig

    project = load_project(root)
    if len(views) != len(report.cameras):
        raise InputError(f"views: the take was tracked from {len(report.cameras)}, got {len(views)}")
    subject = load_subject(project.files.subject)
    rig = load_current_rig(project.files.rig, subject.expressions[subject.neutral].vertices)
    if rig is None:
        raise ProjectError(f"{project.root}: no rig yet (run facesynth rig first)")
    mesh = TexturedMesh.from_template(load_template())
    n = len(report.weights)
    iterators = [iter(v) for v in views]
    for k in range(n):
        rows = []
        for v, it in enumerate(iterators):
            frame = next(it, None)
            if frame is None:
                raise InputError(f"views: view {v} has {k} frames, the take {n}")
            image = unit_range(_rgb(frame))
            drawn = render_rig(
                report.cameras[v], rig, report.weights[k], subject, mesh,
                head=(report.head_R[k], report.head_t[k]), supersample=supersample, background=0.15,
            )  # fmt: skip
            rows.append(np.concatenate([image, drawn], axis=1))
        width = max(r.shape[1] for r in rows)
        yield np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows], axis=0)
    for v, it in enumerate(iterators):
        if next(it, None) is not None:
            raise InputError(f"views: view {v} has more frames than the take's {n}")


def write_take(path: str | os.PathLike[str], report: TrackReport) -> None:
    """Write the take as a Live Link Face CSV (``.csv``) or as a timeline with a rig track
    (``.json``, :func:`facesynth.animation.take_timeline`)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        write_live_link_csv(path, report.take)
    elif suffix == ".json":
        from facesynth.animation import save_timeline, take_timeline

        save_timeline(path, take_timeline(report.take))
    else:
        raise InputError(
            f"output: expected a .csv (Live Link Face's take) or .json (a timeline), got {Path(path).name!r}"
        )
