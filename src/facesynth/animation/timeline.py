"""Timelines (§5): keyframes for blends, head pose and gaze, sampled at any frame rate.

``facesynth/timeline@1``::

    {"format": "facesynth/timeline@1", "duration": 4.0, "fps": 30,
     "tracks": {
       "blend": [{"time": 0, "value": {"neutral": 1}},
                 {"time": 2, "value": {"happy": 1}, "easing": [0.42, 0, 0.58, 1]}],
       "pose":  [{"time": 0, "value": {"rotation_deg": [0, 0, 0], "translation": [0, 0, 0]}}],
       "gaze":  [{"time": 0, "value": [0, 0]}, {"time": 3, "value": [15, 5]}],
       "camera": [{"time": 0, "value": {"azimuth_deg": -20, "distance": 60, "focal_px": 1200}}]}}

A ``rig`` track (issue 16; what ``facesynth track -o take.json`` writes) keyframes the person's
rig instead of a blend of expressions: each value maps ARKit's shape names to weights
(``{"jawOpen": 0.6, "mouthSmileLeft": 0.2}``, missing names 0), interpolated as blends are. A
timeline plays a blend or the rig, not both.

A keyframe's ``easing`` times the segment that *arrives* at it (default linear). Between
keyframes values are interpolated with the eased progress; before the first and after the last
they hold. Blend weights are per expression name, missing names counting as 0 (the neutral
then takes the remainder, :func:`facesynth.expression.weight_column`).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from facesynth.animation.easing import LINEAR, Bezier
from facesynth.errors import FormatError, InputError
from facesynth.fileio import atomic_write_json, check_format, read_versioned_json
from facesynth.typing import F64

__all__ = ["TIMELINE_FORMAT", "FrameState", "Keyframe", "Timeline", "load_timeline", "save_timeline"]

TIMELINE_FORMAT = "facesynth/timeline@1"
TRACKS = ("blend", "pose", "gaze", "camera", "rig")
# A camera keyframe's fields and their defaults (degrees, world units, pixels at 512²).
CAMERA_FIELDS = {"azimuth_deg": 15.0, "elevation_deg": 5.0, "distance": 60.0, "focal_px": 1200.0}


@dataclass(frozen=True)
class Keyframe:
    """A value at a time. ``value``: dict name -> weight (blend), (6,) rotation_deg + translation
    (pose), (2,) yaw, pitch in degrees (gaze). ``easing`` times the segment arriving here."""

    time: float
    value: Any
    easing: Bezier = LINEAR


@dataclass(frozen=True)
class FrameState:
    """Everything a frame needs: blend weights by name, head pose, gaze, the camera
    (azimuth_deg, elevation_deg, distance, focal_px) when the timeline has a camera track, and
    the rig's ARKit weights by name when it has a rig track."""

    time: float
    weights: dict[str, float]
    rotation_deg: F64
    translation: F64
    gaze_deg: F64
    camera: F64 | None = None
    rig_weights: dict[str, float] = field(default_factory=dict)


def _vector(track: str, value: Any, where: str) -> F64:
    if track == "pose":
        if not isinstance(value, Mapping):
            raise InputError(f"{where}: a pose value is {{'rotation_deg': [3], 'translation': [3]}}")
        v = np.concatenate(
            [
                np.asarray(value.get("rotation_deg", [0, 0, 0]), float),
                np.asarray(value.get("translation", [0, 0, 0]), float),
            ]
        )
        if v.shape != (6,):
            raise InputError(f"{where}: rotation_deg and translation need 3 numbers each")
    elif track == "camera":
        if not isinstance(value, Mapping) or set(value) - set(CAMERA_FIELDS):
            raise InputError(f"{where}: a camera value has fields {list(CAMERA_FIELDS)}")
        v = np.array([float(value.get(k, d)) for k, d in CAMERA_FIELDS.items()])
        if not (v[2] > 0 and v[3] > 0):
            raise InputError(f"{where}: distance and focal_px must be positive")
    else:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
        if v.shape != (2,):
            raise InputError(f"{where}: a gaze value is [yaw_deg, pitch_deg]")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{where}: values must be finite")
    return v


def _rig_value(value: Any, where: str) -> None:
    from facesynth.rig.arkit import ARKIT_NAMES

    if not isinstance(value, Mapping) or not all(
        isinstance(n, str) and isinstance(w, (int, float, np.floating)) and np.isfinite(w)
        for n, w in value.items()
    ):
        raise InputError(f"{where}: a rig value maps ARKit shape names to finite weights")
    unknown = sorted(set(value) - set(ARKIT_NAMES))
    if unknown:
        raise InputError(f"{where}: not ARKit shape names: {unknown}")


@dataclass(frozen=True, eq=False)
class Timeline:
    """Keyframed tracks over ``duration`` seconds; validated on construction."""

    duration: float
    tracks: Mapping[str, Sequence[Keyframe]] = field(default_factory=dict)
    fps: float = 30.0
    _times: dict[str, F64] = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise InputError(f"duration: expected a positive number of seconds, got {self.duration}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"fps: expected a positive frame rate, got {self.fps}")
        if self.tracks.get("blend") and self.tracks.get("rig"):
            raise InputError("tracks: a timeline plays a blend of expressions or the rig, not both")
        for name, keys in self.tracks.items():
            if name not in TRACKS:
                raise InputError(f"tracks: unknown track {name!r}; tracks are {list(TRACKS)}")
            times = [k.time for k in keys]
            if any(not (0.0 <= t <= self.duration) for t in times):
                raise InputError(f"tracks.{name}: keyframe times must lie in [0, {self.duration}]")
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise InputError(f"tracks.{name}: keyframe times must increase strictly, got {times}")
            for i, k in enumerate(keys):
                where = f"tracks.{name}[{i}]"
                if name == "blend":
                    if not isinstance(k.value, Mapping) or not all(
                        isinstance(n, str) and np.isfinite(w) for n, w in k.value.items()
                    ):
                        raise InputError(f"{where}: a blend value maps expression names to finite weights")
                elif name == "rig":
                    _rig_value(k.value, where)
                else:
                    _vector(name, k.value, where)
        # Each track's keyframe times, for sampling (searched, not rebuilt per sample).
        object.__setattr__(
            self,
            "_times",
            {n: np.array([k.time for k in keys], dtype=np.float64) for n, keys in self.tracks.items()},
        )

    def expression_names(self) -> list[str]:
        """Every expression the blend track mentions."""
        names: dict[str, None] = {}
        for k in self.tracks.get("blend", ()):
            names.update(dict.fromkeys(k.value))
        return list(names)

    def _segment(self, track: str, t: float) -> tuple[int, float]:
        """Index of the track's keyframe at or before ``t`` and the eased progress toward the
        next (the keyframes' times searched, not listed again: a take has one a frame)."""
        keys = self.tracks[track]
        times = self._times[track]
        j = int(np.searchsorted(times, t, side="right")) - 1
        if j < 0:
            return 0, 0.0
        if j >= len(keys) - 1:
            return len(keys) - 1, 0.0
        u = (t - times[j]) / (times[j + 1] - times[j])
        return j, float(keys[j + 1].easing(u))

    def _weights_at(self, track: str, t: float) -> dict[str, float]:
        weights: dict[str, float] = {}
        keys = self.tracks.get(track, ())
        if keys:
            j, p = self._segment(track, t)
            a = keys[j].value
            b = keys[j + 1].value if p and j + 1 < len(keys) else a
            for name in set(a) | set(b):
                weights[name] = (1 - p) * float(a.get(name, 0.0)) + p * float(b.get(name, 0.0))
        return weights

    def sample(self, t: float) -> FrameState:
        """The state at time ``t`` seconds."""
        weights = self._weights_at("blend", t)
        pose = np.zeros(6)
        if self.tracks.get("pose"):
            pose = self._vector_at("pose", t)
        gaze = self._vector_at("gaze", t) if self.tracks.get("gaze") else np.zeros(2)
        camera = self._vector_at("camera", t) if self.tracks.get("camera") else None
        return FrameState(t, weights, pose[:3], pose[3:], gaze, camera, self._weights_at("rig", t))

    def _vector_at(self, track: str, t: float) -> F64:
        keys = self.tracks[track]
        j, p = self._segment(track, t)
        a = _vector(track, keys[j].value, track)
        if not p or j + 1 >= len(keys):
            return a
        out: F64 = (1 - p) * a + p * _vector(track, keys[j + 1].value, track)
        return out

    def frame_times(self, fps: float | None = None) -> F64:
        """Times of every frame from 0 to the duration at ``fps`` (default the timeline's)."""
        rate = self.fps if fps is None else fps
        if not rate > 0:
            raise InputError(f"fps: expected a positive frame rate, got {rate}")
        out: F64 = np.arange(int(np.floor(self.duration * rate + 1e-9)) + 1) / rate
        return out

    def to_json(self) -> dict[str, Any]:
        tracks: dict[str, Any] = {}
        for name, keys in self.tracks.items():
            entries = []
            for k in keys:
                value = k.value
                if name == "gaze":
                    value = [float(x) for x in np.asarray(value).reshape(-1)]
                elif name == "rig":
                    value = {n: float(w) for n, w in value.items()}
                entry: dict[str, Any] = {"time": k.time, "value": value}
                if k.easing != LINEAR:
                    entry["easing"] = k.easing.to_json()
                entries.append(entry)
            tracks[name] = entries
        return {"format": TIMELINE_FORMAT, "duration": self.duration, "fps": self.fps, "tracks": tracks}

    @classmethod
    def from_json(cls, doc: object, where: str = "timeline") -> Timeline:
        check_format(doc, TIMELINE_FORMAT, where)
        assert isinstance(doc, dict)
        try:
            tracks: dict[str, list[Keyframe]] = {}
            for name, entries in (doc.get("tracks") or {}).items():
                keys = []
                for e in entries:
                    easing = e.get("easing")
                    keys.append(
                        Keyframe(
                            time=float(e["time"]),
                            value=e["value"],
                            easing=LINEAR if easing is None else Bezier(*[float(c) for c in easing]),
                        )
                    )
                tracks[str(name)] = keys
            return cls(duration=float(doc["duration"]), tracks=tracks, fps=float(doc.get("fps", 30.0)))
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise InputError(f"{where}: {exc}") from None
            raise FormatError(f"{where}: malformed timeline ({exc})") from None


def load_timeline(path: str | os.PathLike[str]) -> Timeline:
    return Timeline.from_json(read_versioned_json(path, TIMELINE_FORMAT), where=str(path))


def save_timeline(path: str | os.PathLike[str], timeline: Timeline) -> None:
    atomic_write_json(path, timeline.to_json())
