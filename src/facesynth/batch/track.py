"""A long take tracked in frame ranges on Dask, joined in order (beyond the paper; issue 17).

Tracking is sequential: each frame starts from the last one's pose and weights and is smoothed
toward them (:class:`facesynth.rig.track.RigTracker`). A range therefore starts a little
before its first frame: each task calibrates on the take's calibration frame (the same frame,
so the same neutral offsets and the same placed cameras in every task), tracks
``warmup_frames`` frames before its range to arrive with the state the sequential run has
there, then its range, and keeps the range. With the calibration frame at the take's start
(the default) the first range is the sequential run's exactly; the others differ from it by
what the warm-up did not forget: about 0.6 of the difference a frame (on nersemble-074, 3
frames of warm-up leave 0.048 of a weight, 6 leave 0.007, 10 under 0.003:
``tests/batch/test_track.py``). The head's rotations are all taken relative to one solve of the
calibration frame (that of the range holding it).

The frames are read by each task from the files (a shared file system): image files directly,
a video by decoding from its start up to the range (a range late in a long video decodes
the frames before it again; image files have no such cost).
"""

from __future__ import annotations

import itertools
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.project.track import VIDEO_SUFFIXES, TrackReport, head_angles, read_frames, track_frames
from facesynth.rig.livelink import DEFAULT_FPS, Take
from facesynth.rig.track import TrackOptions

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["count_frames", "track_in_chunks"]


def count_frames(paths: Sequence[str | os.PathLike[str]]) -> int:
    """How many frames one view has: its image files, or the frames of its one video file,
    counted by decoding them with the reader the tracking uses (a container's own frame count
    can disagree with what is decoded)."""
    files = [Path(p) for p in paths]
    frames, _ = read_frames(files)  # checks the files exist and are not a mix of videos and images
    if len(files) == 1 and files[0].suffix.lower() in VIDEO_SUFFIXES:
        return sum(1 for _ in frames)
    return len(files)


def _runs(wanted: list[int]) -> list[tuple[int, int]]:
    """``wanted`` as runs of consecutive frame numbers (start, stop)."""
    runs: list[tuple[int, int]] = []
    for k in wanted:
        if runs and runs[-1][1] == k:
            runs[-1] = (runs[-1][0], k + 1)
        else:
            runs.append((k, k + 1))
    return runs


def _view_frames(paths: list[str], wanted: list[int]) -> Iterator[np.ndarray]:
    """One view's frames at the frame numbers ``wanted``, in that order: image files read as
    asked, a video decoded from its start once per run of consecutive frames."""
    if not (len(paths) == 1 and Path(paths[0]).suffix.lower() in VIDEO_SUFFIXES):
        for k in wanted:
            yield next(read_frames([paths[k]])[0])
        return
    for a, b in _runs(wanted):
        frames, _ = read_frames(paths)
        yield from itertools.islice(frames, a, b)


def _track_chunk(
    root: str,
    views: list[list[str]],
    start: int,
    stop: int,
    warmup: int,
    calibrate_frame: int,
    fps: float,
    focal_px: float | None,
    cameras: list[Camera] | None,
    options: TrackOptions | None,
) -> dict[str, Any]:
    """Track frames ``start`` .. ``stop - 1`` (after the calibration frame and the warm-up);
    returns the range's rows of the report's arrays."""
    first = max(0, start - warmup)
    if first <= calibrate_frame < stop:  # the calibration frame among this range's own
        wanted, calibration, offset = list(range(first, stop)), calibrate_frame - first, 0
    else:  # the calibration frame first, then the range
        wanted, calibration, offset = [calibrate_frame, *range(first, stop)], 0, 1
    report = track_frames(
        root,
        [_view_frames(paths, wanted) for paths in views],
        fps=fps,
        focal_px=focal_px,
        cameras=cameras,
        calibrate_frame=calibration,
        options=options,
    )
    keep = slice(offset + start - first, offset + stop - first)
    lost = [wanted[k] for k in report.lost if keep.start <= k < keep.stop]
    return {
        "arkit": report.take.weights[keep],
        "rotations": report.take.rotations[keep],
        "weights": report.weights[keep],
        "rms_px": report.rms_px[keep],
        "view_rms_px": report.view_rms_px[keep],
        "head_R": report.head_R[keep],
        "head_t": report.head_t[keep],
        "lost": lost,
        "cameras": report.cameras,
        "seconds_detect": report.seconds_detect,
        "seconds_solve": report.seconds_solve,
    }


def track_in_chunks(
    client: Client,
    root: str | os.PathLike[str],
    views: Sequence[Sequence[str | os.PathLike[str]]],
    *,
    fps: float,
    chunk_frames: int = 300,
    warmup_frames: int = 15,
    calibrate_frame: int = 0,
    focal_px: float | None = None,
    cameras: Sequence[Camera] | None = None,
    options: TrackOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TrackReport:
    """Track the synchronised ``views`` (per view: one video file or its image files) with the
    rig of the project at ``root``, as :func:`facesynth.project.track.track_frames` does, in
    ranges of ``chunk_frames`` frames on ``client``'s workers, each range preceded by
    ``warmup_frames`` (see the module). ``progress(frames done, frames)`` as ranges finish.

    Raises:
        InputError: views of different lengths, a calibration frame outside them, a chunk
            below 1 frame or a negative warm-up; what ``track_frames`` raises, from the range
            that raised it.
    """
    from distributed import as_completed

    if not (isinstance(chunk_frames, int) and chunk_frames >= 1):
        raise InputError(f"chunk_frames: expected 1 or more, got {chunk_frames!r}")
    if not (isinstance(warmup_frames, int) and warmup_frames >= 0):
        raise InputError(f"warmup_frames: expected 0 or more, got {warmup_frames!r}")
    if not views:
        raise InputError("views: expected the frames of one view or more")
    paths = [[str(Path(p).resolve()) for p in v] for v in views]
    counts = [count_frames(v) for v in paths]
    if len(set(counts)) != 1:
        raise InputError(f"views: the views have different numbers of frames ({counts})")
    n = counts[0]
    if not (0 <= calibrate_frame < n):
        raise InputError(f"calibrate_frame: expected 0..{n - 1}, got {calibrate_frame}")
    given = None if cameras is None else list(cameras)
    ranges = [(a, min(a + chunk_frames, n)) for a in range(0, n, chunk_frames)]
    tasks = {
        client.submit(
            _track_chunk, str(Path(root).resolve()), paths, a, b, warmup_frames, calibrate_frame, fps,
            focal_px, given, options, key=f"facesynth-track-{a}-{b}-{uuid.uuid4().hex}", pure=False,
        ): (a, b)
        for a, b in ranges
    }  # fmt: skip
    parts: dict[int, dict[str, Any]] = {}
    done = 0
    for task in as_completed(tasks):
        a, b = tasks[task]
        parts[a] = task.result()
        if len(parts[a]["weights"]) != b - a:
            raise InputError(f"views: frames {a}..{b - 1} could not all be read (the files changed?)")
        done += b - a
        if progress is not None:
            progress(done, n)
    ordered = [parts[a] for a, _ in ranges]

    def joined(name: str) -> np.ndarray:
        return np.concatenate([p[name] for p in ordered], axis=0)

    # Every range's head rotations relative to one solve of the calibration frame (the range
    # holding it: the others solved it afresh, a hair apart).
    head_R = joined("head_R")
    rotations = joined("rotations")
    calib_R = head_R[calibrate_frame]
    for k in range(n):
        rotations[k, :3] = head_angles(calib_R.T @ head_R[k])
    take = Take(times_s=np.arange(n) / fps, weights=joined("arkit"), rotations=rotations, fps=DEFAULT_FPS)
    return TrackReport(
        take=take,
        weights=joined("weights"),
        rms_px=joined("rms_px"),
        view_rms_px=joined("view_rms_px"),
        lost=tuple(k for p in ordered for k in p["lost"]),
        cameras=tuple(ordered[0]["cameras"]),
        head_R=head_R,
        head_t=joined("head_t"),
        seconds_detect=sum(p["seconds_detect"] for p in ordered),
        seconds_solve=sum(p["seconds_solve"] for p in ordered),
    )
