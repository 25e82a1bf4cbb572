"""Live Link Face takes: the CSV that Epic's Live Link Face app records (one row per frame:
timecode, the blend shape count, ARKit's 52 weights, the head's and each eye's yaw, pitch and
roll).

The columns are ARKit's shapes in Apple's order with a capital first letter (``EyeBlinkLeft``
... ``TongueOut``), then ``HeadYaw, HeadPitch, HeadRoll, LeftEyeYaw, LeftEyePitch,
LeftEyeRoll, RightEyeYaw, RightEyePitch, RightEyeRoll`` (61 values, which is the
``BlendShapeCount`` column). The timecode is ``HH:MM:SS:FF.fff``: frame ``FF`` and its
fraction at the take's frame rate.

Rotations are radians. A :class:`Take` holds them in facesynth's head-pose convention (yaw
toward the person's left, pitch up, roll toward the person's right shoulder:
``R = R_y(yaw) R_x(-pitch) R_z(roll)`` in the template's frame, x to the person's left, y up,
z out of the face; :func:`facesynth.expression.head_pose_rotation`); the file holds Live Link
Face's, each of the nine the opposite sign (:data:`LIVE_LINK_SIGNS`), converted on reading and
writing. How the signs were found: in public Live Link Face recordings, frames whose gaze
shapes say the eyes look to the person's left and up (``EyeLookOutLeft`` and
``EyeLookInRight`` 0.9-1.0, ``EyeLookUp*`` 0.65) record both eyes' yaw at -0.54 to -0.59 and
their pitch at -0.34 (and looking down, ``EyeLookDown*`` 0.28, a pitch of +0.17): Live Link's
yaw is positive toward the person's right, its pitch positive down. The recordings found had
the head's rotation switched off (zeros), so the head's signs are taken to be the eyes' (the
app turns both from ARKit's transforms the same way). The roll's is inferred: as angles of
right-handed rotations about facesynth's (and ARKit's) axes, Live Link's pitch is the rotation
about x with its sign (facesynth's pitch up is minus it) and its yaw the rotation about y with
the opposite sign, which is what mirroring the x axis does (the rotation about the mirrored
axis keeps its sign, those about the other two flip); the rotation about z, the roll, then
flips too. Neither the head's signs nor the roll's are checked against a recording here.
Takes written by facesynth before this convention (December 2026) hold facesynth's signs:
read now, their rotations come back negated.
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

__all__ = [
    "DEFAULT_FPS",
    "LIVE_LINK_COLUMNS",
    "LIVE_LINK_SIGNS",
    "ROTATION_COLUMNS",
    "Take",
    "read_live_link_csv",
    "write_live_link_csv",
]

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
# Live Link Face's sign of each rotation column against facesynth's (see the module's text).
LIVE_LINK_SIGNS: F64 = np.full(len(ROTATION_COLUMNS), -1.0)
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
            :data:`ROTATION_COLUMNS`' order, in facesynth's convention (yaw toward the
            person's left, pitch up, roll toward their right shoulder; the CSV file's are Live
            Link Face's, the opposite signs).
        fps: the rate the timecodes count frames at (not necessarily the samples' rate: a
            30 frames-a-second take written at 60 numbers its frames 0, 2, 4, ...).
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
        _check_fps(self.fps)
        _timecode_seconds(self.start_timecode, self.fps, "start_timecode", InputError)

    def frame(self, i: int) -> dict[str, float]:
        """ARKit name -> weight of frame ``i``."""
        return dict(zip(ARKIT_NAMES, (float(x) for x in self.weights[i]), strict=True))


def _timecode_seconds(code: str, fps: float, where: str, error: type[InputError] = FormatError) -> float:
    try:
        hh, mm, ss, ff = code.strip().split(":")
        h, m, sec, frame = int(hh), int(mm), int(ss), float(ff)
    except ValueError:
        raise error(f"{where}: expected a timecode HH:MM:SS:FF.fff, got {code!r}") from None
    if not (h >= 0 and 0 <= m < 60 and 0 <= sec < 60 and 0.0 <= frame < fps):
        raise error(f"{where}: {code!r} is not a timecode at {fps:g} frames a second")
    return (h * 60 + m) * 60 + sec + frame / fps


def _timecode(seconds: float, fps: float) -> str:
    # Rounded to a thousandth of a frame first, then split, so that the frame field never
    # reads as the frame rate itself (59.9996 -> the next second's 00.000).
    milli_per_second = round(fps * 1000)
    total = round(seconds * fps * 1000)
    whole, rest = divmod(total, milli_per_second)
    hh, rem = divmod(int(whole), 3600)
    mm, ss = divmod(rem, 60)
    return f"{hh:02d}:{mm:02d}:{ss:02d}:{rest / 1000:06.3f}"


def _check_fps(fps: float) -> None:
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise InputError(f"fps: expected a positive frame rate, got {fps!r}")


def read_live_link_csv(path: str | os.PathLike[str], *, fps: float = DEFAULT_FPS) -> Take:
    """Read a Live Link Face CSV take.

    Args:
        fps: the rate the timecodes count frames at (Live Link Face's is 60 by default; the
            file does not say; facesynth writes every take's at 60, whatever its samples' rate).
    Raises:
        InputError: ``fps`` not a positive number.
        FormatError: a missing column, a row that is not finite numbers, times that do not
            increase.
    """
    _check_fps(fps)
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
            numbers = [float(row[col[c]]) for c in LIVE_LINK_COLUMNS[2:]]
            codes.append(row[col["Timecode"]])
        except (ValueError, IndexError):
            raise FormatError(f"{p}: line {line}: expected {len(LIVE_LINK_COLUMNS)} numbers") from None
        if not all(np.isfinite(numbers)):
            raise FormatError(f"{p}: line {line}: a weight or rotation that is not a finite number")
        values.append(numbers)
    if not codes:
        raise FormatError(f"{p}: no frames")
    seconds = np.array([_timecode_seconds(c, fps, f"{p}: line {i + 2}") for i, c in enumerate(codes)])
    if np.any(np.diff(seconds) <= 0):
        raise FormatError(f"{p}: timecodes do not increase (is the frame rate {fps:g}?)")
    v = np.asarray(values, dtype=np.float64)
    return Take(
        times_s=seconds - seconds[0],
        weights=v[:, :52],
        rotations=v[:, 52:] * LIVE_LINK_SIGNS,
        fps=fps,
        start_timecode=codes[0],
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
                *(repr(float(x)) for x in r * LIVE_LINK_SIGNS + 0.0),  # + 0.0: no "-0.0"
            ]
        )
    atomic_write_bytes(path, out.getvalue().encode("utf-8"))
