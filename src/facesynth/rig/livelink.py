"""Live Link Face takes: the CSV that Epic's Live Link Face app records (one row per frame:
timecode, the blend shape count, ARKit's 52 weights, the head's and each eye's yaw, pitch and
roll).

The columns are ARKit's shapes in Apple's order with a capital first letter (``EyeBlinkLeft``
... ``TongueOut``), then ``HeadYaw, HeadPitch, HeadRoll, LeftEyeYaw, LeftEyePitch,
LeftEyeRoll, RightEyeYaw, RightEyePitch, RightEyeRoll`` (61 values, which is the
``BlendShapeCount`` column). Rotations are kept as the file has them (radians). The timecode is
``HH:MM:SS:FF.fff``: frame ``FF`` and its fraction at the take's frame rate.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facesynth.checks import as_array
from facesynth.errors import FormatError, InputError
from facesynth.fileio import atomic_write_bytes
from facesynth.rig.arkit import ARKIT_NAMES
from facesynth.typing import F64

__all__ = ["LIVE_LINK_COLUMNS", "ROTATION_COLUMNS", "Take", "read_live_link_csv", "write_live_link_csv"]

ROTATION_COLUMNS: tuple[str, ...] = (
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
)
LIVE_LINK_COLUMNS: tuple[str, ...] = (
    "Timecode",
    "BlendShapeCount",
    *(n[0].upper() + n[1:] for n in ARKIT_NAMES),
    *ROTATION_COLUMNS,
)
DEFAULT_FPS = 60.0


@dataclass(frozen=True, eq=False)
class Take:
    """A performance as ARKit weights over time.

    Attributes:
        times_s: (N,) float64 seconds from the take's start, increasing.
        weights: (N, 52) float64 ARKit weights in :data:`ARKIT_NAMES`' order.
        rotations: (N, 9) float64 head yaw, pitch, roll, then each eye's (radians), in
            :data:`ROTATION_COLUMNS`' order.
        fps: the frame rate the timecodes count frames at.
        start_timecode: the first frame's timecode (``HH:MM:SS:FF.fff``), kept for writing.
    """

    times_s: F64
    weights: F64
    rotations: F64
    fps: float = DEFAULT_FPS
    start_timecode: str = "00:00:00:00.000"

    def __post_init__(self) -> None:
        t = as_array(self.times_s, "times_s", ("N",), finite=True)
        if np.any(np.diff(t) <= 0):
            raise InputError("times_s: expected increasing times")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "weights", as_array(self.weights, "weights", (len(t), 52), finite=True))
        object.__setattr__(self, "rotations", as_array(self.rotations, "rotations", (len(t), 9), finite=True))
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"fps: expected a positive frame rate, got {self.fps!r}")
        _timecode_seconds(self.start_timecode, self.fps, "start_timecode")

    def frame(self, i: int) -> dict[str, float]:
        """ARKit name -> weight of frame ``i``."""
        return dict(zip(ARKIT_NAMES, (float(x) for x in self.weights[i]), strict=True))


def _timecode_seconds(code: str, fps: float, where: str) -> float:
    try:
        hh, mm, ss, ff = code.strip().split(":")
        return (int(hh) * 60 + int(mm)) * 60 + int(ss) + float(ff) / fps
    except ValueError:
        raise FormatError(f"{where}: expected a timecode HH:MM:SS:FF.fff, got {code!r}") from None


def _timecode(seconds: float, fps: float) -> str:
    whole = int(np.floor(seconds + 1e-9))
    frames = (seconds - whole) * fps
    hh, rem = divmod(whole, 3600)
    mm, ss = divmod(rem, 60)
    return f"{hh:02d}:{mm:02d}:{ss:02d}:{frames:06.3f}"


def read_live_link_csv(path: str | os.PathLike[str], *, fps: float = DEFAULT_FPS) -> Take:
    """Read a Live Link Face CSV take.

    Args:
        fps: the frame rate the take was recorded at (Live Link Face records 60 by default; the
            file does not say).
    Raises:
        FormatError: a missing column, a row that is not numbers, times that do not increase.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise FormatError(f"{p}: cannot read ({exc.strerror})") from None
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise FormatError(f"{p}: empty file") from None
    missing = [c for c in LIVE_LINK_COLUMNS if c not in header]
    if missing:
        raise FormatError(f"{p}: not a Live Link Face take: no column {', '.join(missing[:5])}")
    col = {name: header.index(name) for name in LIVE_LINK_COLUMNS}
    codes, values = [], []
    for line, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            codes.append(row[col["Timecode"]])
            values.append([float(row[col[c]]) for c in LIVE_LINK_COLUMNS[2:]])
        except (ValueError, IndexError):
            raise FormatError(f"{p}: line {line}: expected {len(LIVE_LINK_COLUMNS)} numbers") from None
    if not codes:
        raise FormatError(f"{p}: no frames")
    seconds = np.array([_timecode_seconds(c, fps, f"{p}: line {i + 2}") for i, c in enumerate(codes)])
    if np.any(np.diff(seconds) <= 0):
        raise FormatError(f"{p}: timecodes do not increase (is the frame rate {fps:g}?)")
    v = np.asarray(values, dtype=np.float64)
    return Take(
        times_s=seconds - seconds[0], weights=v[:, :52], rotations=v[:, 52:], fps=fps, start_timecode=codes[0]
    )


def write_live_link_csv(path: str | os.PathLike[str], take: Take) -> None:
    """Write ``take`` as a Live Link Face CSV (atomically)."""
    start = _timecode_seconds(take.start_timecode, take.fps, "start_timecode")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(LIVE_LINK_COLUMNS)
    for t, w, r in zip(take.times_s, take.weights, take.rotations, strict=True):
        writer.writerow(
            [
                _timecode(start + float(t), take.fps),
                61,
                *(repr(float(x)) for x in w),
                *(repr(float(x)) for x in r),
            ]
        )
    atomic_write_bytes(path, out.getvalue().encode("utf-8"))
