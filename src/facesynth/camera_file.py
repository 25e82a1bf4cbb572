"""``facesynth/cameras@1`` documents: every camera under its image's name, plus 3D points."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import FormatError
from facesynth.fileio import atomic_write_json, check_format, read_versioned_json

__all__ = ["CAMERAS_FORMAT", "CameraSet", "load_cameras", "save_cameras"]

CAMERAS_FORMAT = "facesynth/cameras@1"


@dataclass(frozen=True)
class CameraSet:
    """Cameras keyed by image name and the recovered 3D feature points keyed by vertex id.

    Attributes:
        cameras: image name -> Camera.
        points: template vertex id -> (3,) float64 world position.
        rms_px: RMS reprojection error of the solution that produced this set, if known.
        extra: any further top-level fields of the document, kept as they were.
    """

    cameras: Mapping[str, Camera]
    points: Mapping[int, NDArray[np.float64]] = field(default_factory=dict)
    rms_px: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "format": CAMERAS_FORMAT,
            "cameras": {name: cam.to_json() for name, cam in self.cameras.items()},
            "points": {str(v): np.asarray(p, dtype=float).tolist() for v, p in self.points.items()},
        }
        if self.rms_px is not None:
            doc["rms_px"] = float(self.rms_px)
        doc.update(self.extra)
        return doc

    @classmethod
    def from_json(cls, doc: object, where: str = "cameras") -> CameraSet:
        check_format(doc, CAMERAS_FORMAT, where)
        assert isinstance(doc, dict)
        cams_doc = doc.get("cameras")
        if not isinstance(cams_doc, dict) or not cams_doc:
            raise FormatError(f"{where}: 'cameras' must be a non-empty object")
        cameras = {
            str(name): Camera.from_json(entry, where=f"{where}: cameras.{name}")
            for name, entry in cams_doc.items()
        }
        points: dict[int, NDArray[np.float64]] = {}
        for key, value in (doc.get("points") or {}).items():
            try:
                vid = int(key)
                p = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise FormatError(f"{where}: points.{key}: expected a vertex id and 3 numbers") from None
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise FormatError(f"{where}: points.{key}: expected 3 finite numbers")
            points[vid] = p
        rms = doc.get("rms_px")
        known = {"format", "cameras", "points", "rms_px"}
        extra = {k: v for k, v in doc.items() if k not in known}
        return cls(
            cameras=cameras,
            points=points,
            rms_px=None if rms is None else float(rms),
            extra=extra,
        )


def load_cameras(path: str | os.PathLike[str]) -> CameraSet:
    """Read a ``facesynth/cameras@1`` file."""
    return CameraSet.from_json(read_versioned_json(path, CAMERAS_FORMAT), where=str(path))


def save_cameras(path: str | os.PathLike[str], cameras: CameraSet) -> None:
    """Write a ``facesynth/cameras@1`` file atomically."""
    atomic_write_json(path, cameras.to_json())
