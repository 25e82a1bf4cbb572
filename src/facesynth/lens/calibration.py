"""Known camera intrinsics and lens distortion: ``facesynth/calibration@1`` documents.

The paper's cameras are ideal pinholes (§2.1). Real lenses bend straight lines (the UTwente rig's
radial coefficient k1 is about -0.2, a corner pixel off by several pixels), so photographs with a
known calibration are undistorted first (:func:`undistort_image`, :func:`undistort_points`) and
every later stage sees pinhole images with the calibrated focal length and principal point.
Distortion follows OpenCV's model: coefficients ``(k1, k2, p1, p2, k3)`` on normalised
coordinates (Brown 1966; OpenCV ``calibrateCamera``).

Document::

    {"format": "facesynth/calibration@1",
     "cameras": {"left": {"width": 1024, "height": 1024, "f": 1546.6, "cx": 553.6, "cy": 520.2,
                          "distortion": [-0.207, 0.214, 0, 0, 0],
                          "R": [[...]], "t": [...]}},      # optional: pose in the rig's frame
     "rms_px": 0.13}
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import FormatError, InputError
from facesynth.fileio import atomic_write_json, read_versioned_json
from facesynth.typing import F64

__all__ = [
    "CALIBRATION_FORMAT",
    "Calibration",
    "Intrinsics",
    "load_calibration",
    "save_calibration",
    "undistort_image",
    "undistort_points",
]

CALIBRATION_FORMAT = "facesynth/calibration@1"


@dataclass(frozen=True)
class Intrinsics:
    """One camera's calibrated intrinsics.

    Attributes:
        width, height: image size the calibration holds for, pixels.
        f: focal length, pixels (square pixels).
        cx, cy: principal point, pixels (``(0, 0)`` = centre of the top-left pixel).
        distortion: (5,) float64 OpenCV coefficients ``k1, k2, p1, p2, k3``.
        R_cam_rig, t_cam_rig: optional pose in the rig's frame (``X_cam = R X_rig + t``,
            calibration-target units), when the cameras were calibrated together.
    """

    width: int
    height: int
    f: float
    cx: float
    cy: float
    distortion: F64 = field(default_factory=lambda: np.zeros(5))
    R_cam_rig: F64 | None = None
    t_cam_rig: F64 | None = None

    def __post_init__(self) -> None:
        w, h = self.width, self.height
        if not (isinstance(w, int) and isinstance(h, int) and w > 0 and h > 0):
            raise InputError(f"width, height: expected positive integers, got {self.width}, {self.height}")
        for name in ("f", "cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"{name}: expected a finite number, got {getattr(self, name)}")
        if not self.f > 0:
            raise InputError(f"f: expected a positive focal length in pixels, got {self.f}")
        d = np.asarray(self.distortion, dtype=np.float64).ravel()
        if d.shape != (5,) or not np.all(np.isfinite(d)):
            raise InputError(f"distortion: expected 5 finite numbers (k1, k2, p1, p2, k3), got {d.tolist()}")
        object.__setattr__(self, "distortion", d)

    @property
    def K(self) -> F64:
        return np.array([[self.f, 0.0, self.cx], [0.0, self.f, self.cy], [0.0, 0.0, 1.0]])

    @property
    def K_pinhole(self) -> F64:
        """The ideal camera undistorted images are resampled to: the same focal length, the
        principal point at the image centre (the paper's assumption, §2.1)."""
        cx, cy = (self.width - 1) / 2, (self.height - 1) / 2
        return np.array([[self.f, 0.0, cx], [0.0, self.f, cy], [0.0, 0.0, 1.0]])

    @property
    def is_pinhole(self) -> bool:
        """True when undistortion would change nothing."""
        return not np.any(self.distortion != 0) and np.allclose(self.K, self.K_pinhole)

    def camera(self, R: F64, t: F64) -> Camera:
        """A :class:`Camera` for undistorted images (:attr:`K_pinhole`)."""
        return Camera.centred(R, t, self.f, self.width, self.height)

    def check_size(self, width: int, height: int, name: str) -> None:
        if (width, height) != (self.width, self.height):
            raise InputError(
                f"{name}: the photograph is {width} x {height} but its calibration is for "
                f"{self.width} x {self.height}"
            )

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "width": self.width,
            "height": self.height,
            "f": self.f,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": self.distortion.tolist(),
        }
        if self.R_cam_rig is not None and self.t_cam_rig is not None:
            doc["R"] = np.asarray(self.R_cam_rig).tolist()
            doc["t"] = np.asarray(self.t_cam_rig).tolist()
        return doc

    @classmethod
    def from_json(cls, entry: object, where: str) -> Intrinsics:
        if not isinstance(entry, dict):
            raise FormatError(f"{where}: expected an object")
        try:
            R = entry.get("R")
            t = entry.get("t")
            out = cls(
                width=int(entry["width"]),
                height=int(entry["height"]),
                f=float(entry["f"]),
                cx=float(entry.get("cx", (int(entry["width"]) - 1) / 2)),
                cy=float(entry.get("cy", (int(entry["height"]) - 1) / 2)),
                distortion=np.asarray(entry.get("distortion", [0.0] * 5), dtype=np.float64),
                R_cam_rig=None if R is None else np.asarray(R, dtype=np.float64),
                t_cam_rig=None if t is None else np.asarray(t, dtype=np.float64),
            )
        except KeyError as exc:
            raise FormatError(f"{where}: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise FormatError(f"{where}: {exc}") from None
        if (out.R_cam_rig is None) != (out.t_cam_rig is None):
            raise FormatError(f"{where}: give both 'R' and 't' or neither")
        R, t = out.R_cam_rig, out.t_cam_rig
        if R is not None and (R.shape != (3, 3) or np.asarray(t).shape != (3,)):
            raise FormatError(f"{where}: 'R' must be 3 x 3 and 't' 3 numbers")
        return out


@dataclass(frozen=True)
class Calibration:
    """Intrinsics per camera name (the photographs' file stems), and the calibration's RMS."""

    cameras: Mapping[str, Intrinsics]
    rms_px: float | None = None

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "format": CALIBRATION_FORMAT,
            "cameras": {k: v.to_json() for k, v in self.cameras.items()},
        }
        if self.rms_px is not None:
            doc["rms_px"] = float(self.rms_px)
        return doc

    @classmethod
    def from_json(cls, doc: dict[str, Any], where: str) -> Calibration:
        cams = doc.get("cameras")
        if not isinstance(cams, dict) or not cams:
            raise FormatError(f"{where}: 'cameras' must be a non-empty object")
        rms = doc.get("rms_px")
        return cls(
            cameras={str(k): Intrinsics.from_json(v, f"{where}: cameras.{k}") for k, v in cams.items()},
            rms_px=None if rms is None else float(rms),
        )


def load_calibration(path: str | os.PathLike[str]) -> Calibration:
    """Read a ``facesynth/calibration@1`` file (raises :class:`FormatError` naming the field)."""
    return Calibration.from_json(read_versioned_json(path, CALIBRATION_FORMAT), str(path))


def save_calibration(path: str | os.PathLike[str], calibration: Calibration) -> None:
    atomic_write_json(path, calibration.to_json())


def undistort_points(xy: F64, intrinsics: Intrinsics) -> F64:
    """(N, 2) pixel positions in the photograph -> where the ideal camera
    (:attr:`Intrinsics.K_pinhole`) sees them."""
    import cv2

    p = np.asarray(xy, dtype=np.float64).reshape(-1, 1, 2)
    if intrinsics.is_pinhole or len(p) == 0:
        return p.reshape(-1, 2).copy()
    out = cv2.undistortPoints(p, intrinsics.K, intrinsics.distortion, P=intrinsics.K_pinhole)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def undistort_image(image: NDArray[np.float32], intrinsics: Intrinsics) -> NDArray[np.float32]:
    """The photograph resampled (bilinearly) as the ideal camera (:attr:`Intrinsics.K_pinhole`)
    sees it."""
    import cv2

    h, w = image.shape[:2]
    intrinsics.check_size(w, h, "image")
    if intrinsics.is_pinhole:
        return image
    K = intrinsics.K
    mx, my = cv2.initUndistortRectifyMap(
        K, intrinsics.distortion, None, intrinsics.K_pinhole, (w, h), cv2.CV_32FC1
    )
    out = cv2.remap(image, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.asarray(out, dtype=np.float32)
