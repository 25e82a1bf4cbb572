"""A long timeline rendered in frame ranges on Dask, joined in order (beyond the paper; issue 17).

Every frame of a timeline depends on its time alone (:func:`facesynth.animation.render_frames`),
so ranges of frames render anywhere: each task renders its range to PNG files named by their
frame numbers, and the frames are joined in order into the output (a video or GIF encoded
from them; for a PNG folder the tasks write into it directly). The PNGs hold the frames as
the single-process render quantises them (8 bits, rounded), so the joined output is the same
frame for frame.
"""

from __future__ import annotations

import functools
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from facesynth.animation import AnimationInputs, load_animation_inputs, render_frames, write_animation
from facesynth.errors import InputError
from facesynth.expression.io import SUBJECT_FILE
from facesynth.images import load_image, save_image
from facesynth.rig.io import RIG_FILE
from facesynth.typing import F64

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["frame_file", "render_in_chunks"]

VIDEO_SUFFIXES = (".mp4", ".gif")


def frame_file(folder: Path, k: int) -> Path:
    """Frame ``k``'s PNG in ``folder`` (``write_animation``'s naming for a PNG folder)."""
    return folder / f"frame_{k:05d}.png"


@functools.lru_cache(maxsize=4)
def _inputs(timeline: str, subject: str, rig: str | None, stamp: tuple[float, ...]) -> AnimationInputs:
    """The inputs, loaded once per worker for a batch's chunks (``stamp``: the files' times of
    change, so a changed file is loaded again)."""
    return load_animation_inputs(timeline, subject, rig)


def _stamp(*paths: str | None) -> tuple[float, ...]:
    return tuple(os.stat(p).st_mtime_ns if p and os.path.exists(p) else 0.0 for p in paths)


def _render_chunk(
    timeline: str, subject: str, rig: str | None, size: int, fps: float, start: int, stop: int, folder: str
) -> int:
    """Render frames ``start`` .. ``stop - 1`` into ``folder``; returns how many."""
    from facesynth.template import load_template

    subject_file = str(Path(subject) / SUBJECT_FILE)
    rig_file = None if rig is None else str(Path(rig) / RIG_FILE)
    inputs = _inputs(timeline, subject, rig, _stamp(timeline, subject_file, rig_file))
    frames = render_frames(
        inputs.timeline, inputs.subject, load_template(), size=size, fps=fps, rig=inputs.rig,
        frames=range(start, stop),
    )  # fmt: skip
    out = Path(folder)
    for k, frame in zip(range(start, stop), frames, strict=True):
        save_image(frame_file(out, k), frame)
    return stop - start


def render_in_chunks(
    client: Client,
    timeline: str | os.PathLike[str],
    subject: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    size: int = 512,
    fps: float | None = None,
    rig: str | os.PathLike[str] | None = None,
    chunk_frames: int = 200,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Render ``timeline`` played by ``subject`` (and ``rig``, as ``facesynth animate``) to
    ``output`` (``.mp4``, ``.gif`` or a folder of PNG frames) in ranges of ``chunk_frames``
    frames on ``client``'s workers, which must see the files at the same paths. Returns the frame
    count. ``progress(frames done, frames)`` as ranges finish.

    Raises:
        InputError: a chunk size below 1, or what :func:`load_animation_inputs` raises.
    """
    from distributed import as_completed

    if not (isinstance(chunk_frames, int) and chunk_frames >= 1):
        raise InputError(f"chunk_frames: expected 1 or more, got {chunk_frames!r}")
    paths = [str(Path(p).resolve()) for p in (timeline, subject)]
    # Loaded here first: a wrong file is reported before any task runs, and the frame count known.
    inputs = load_animation_inputs(paths[0], paths[1], rig)
    # The rig's folder said to the workers (its default resolved here), so that a worker that
    # outlives a batch sees a rig made again.
    rig_path = None
    if inputs.rig is not None:
        rig_path = str(Path(rig).resolve() if rig else Path(paths[1]).parent / "rig")
    rate = float(fps or inputs.timeline.fps)
    n = len(inputs.timeline.frame_times(rate))
    out = Path(output).resolve()
    video = out.suffix.lower() in VIDEO_SUFFIXES
    folder = out.with_name(f".{out.name}.frames") if video else out
    folder.mkdir(parents=True, exist_ok=True)
    ranges = [(a, min(a + chunk_frames, n)) for a in range(0, n, chunk_frames)]
    tasks = {
        client.submit(
            _render_chunk, paths[0], paths[1], rig_path, size, rate, a, b, str(folder),
            key=f"facesynth-frames-{a}-{b}-{uuid.uuid4().hex}", pure=False,
        ): b - a
        for a, b in ranges
    }  # fmt: skip
    done = 0
    try:
        for task in as_completed(tasks):
            task.result()  # a chunk that failed is raised here
            done += tasks[task]
            if progress is not None:
                progress(done, n)
        if not video:
            return n

        def frames() -> Iterator[F64]:
            for k in range(n):
                yield np.asarray(load_image(frame_file(folder, k)), dtype=np.float64)

        return write_animation(out, frames(), rate)
    finally:
        if video:
            shutil.rmtree(folder, ignore_errors=True)  # the frames were only on their way
