"""A Live Link Face take (:class:`facesynth.rig.Take`, what ``facesynth track`` finds) as a
timeline: its ARKit weights as the ``rig`` track, its head rotation as the ``pose`` track, one
keyframe a sample (what ``animate``, the GLB export and the studio's timeline play)."""

from __future__ import annotations

import numpy as np

from facesynth.animation.timeline import Keyframe, Timeline
from facesynth.errors import InputError
from facesynth.rig.arkit import ARKIT_NAMES
from facesynth.rig.livelink import Take

__all__ = ["take_timeline"]

# Weights this small are left out of a keyframe (missing names are 0): a take's idle shapes
# would otherwise fill the file.
QUIET_WEIGHT = 1e-4


def take_timeline(take: Take) -> Timeline:
    """The timeline of ``take``: its times from 0, a rig keyframe a sample (ARKit names), the
    head's yaw, pitch and roll (the take's first three rotations, radians) as pose keyframes in
    degrees; the frame rate the samples' own (their median spacing).

    Raises:
        InputError: fewer than two samples (a timeline needs a duration).
    """
    times = np.asarray(take.times_s, dtype=np.float64) - float(take.times_s[0])
    if len(times) < 2:
        raise InputError("take: a timeline needs two samples or more")
    rig = []
    pose = []
    for k, t in enumerate(times):
        row = take.weights[k]
        rig.append(
            Keyframe(
                float(t),
                {n: float(w) for n, w in zip(ARKIT_NAMES, row, strict=True) if abs(w) > QUIET_WEIGHT},
            )
        )
        yaw, pitch, roll = np.degrees(take.rotations[k, :3])
        pose.append(
            Keyframe(
                float(t),
                {"rotation_deg": [float(yaw), float(pitch), float(roll)], "translation": [0.0, 0.0, 0.0]},
            )
        )
    fps = 1.0 / float(np.median(np.diff(times)))
    return Timeline(duration=float(times[-1]), tracks={"rig": rig, "pose": pose}, fps=round(fps, 6))
