"""The pinhole camera and the paper's ``(s, eta)`` parametrization (§2.1).

Convention (DESIGN.md): ``X_cam = R @ X_world + t``; pixel ``x = f X_cam[0] / X_cam[2] + cx``,
``y = f X_cam[1] / X_cam[2] + cy``; +z_cam looks forward, +y_cam points down the image; square
pixels, no skew; ``(0, 0)`` is the centre of the top-left pixel.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.errors import CameraError, FormatError
from facesynth.typing import F64

__all__ = ["Camera", "PaperParams"]

# How far R may be from orthonormal (max abs entry of R R^T - I) before we refuse it.
ROTATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PaperParams:
    """A camera in the paper's parametrization (§2.1): ``eta = 1 / t_z``, ``s = f * eta``.

    Projection: ``x - cx = s (r_x . p + t_x) / (1 + eta r_z . p)``, likewise for y.

    Attributes:
        R: (3, 3) float64 world-to-camera rotation.
        tx, ty: the camera translation's first two entries (world units).
        eta: inverse distance ``1 / t_z`` (1 / world units).
        s: world-to-image scale ``f * eta`` (pixels per world unit).
    """

    R: F64
    tx: float
    ty: float
    eta: float
    s: float


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera.

    Attributes:
        R: (3, 3) float64 rotation ``R_cam_world``.
        t: (3,) float64 translation, ``X_cam = R @ X_world + t``.
        f: focal length in pixels (> 0).
        cx, cy: principal point in pixels.
        width, height: image size in pixels.
    """

    R: F64
    t: F64
    f: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        R = np.array(self.R, dtype=np.float64)
        t = np.array(self.t, dtype=np.float64).reshape(-1)
        if R.shape != (3, 3):
            raise CameraError(f"R: expected a (3, 3) matrix, got shape {R.shape}")
        if t.shape != (3,):
            raise CameraError(f"t: expected 3 numbers, got shape {t.shape}")
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
            raise CameraError("R and t must be finite")
        if np.max(np.abs(R @ R.T - np.eye(3))) > ROTATION_TOLERANCE or np.linalg.det(R) < 0:
            raise CameraError("R: expected a rotation matrix (orthonormal, determinant +1)")
        for name in ("f", "cx", "cy"):
            if not math.isfinite(float(getattr(self, name))):
                raise CameraError(f"{name}: expected a finite number, got {getattr(self, name)}")
        if float(self.f) <= 0:
            raise CameraError(f"f: expected a positive focal length in pixels, got {self.f}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CameraError(f"width, height: expected positive sizes, got {self.width}x{self.height}")
        R.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "f", float(self.f))
        object.__setattr__(self, "cx", float(self.cx))
        object.__setattr__(self, "cy", float(self.cy))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def centred(cls, R: ArrayLike, t: ArrayLike, f: float, width: int, height: int) -> Camera:
        """A camera with the principal point at the image centre ``((W-1)/2, (H-1)/2)``."""
        return cls(
            R=np.asarray(R, dtype=np.float64),
            t=np.asarray(t, dtype=np.float64),
            f=f,
            cx=(width - 1) / 2.0,
            cy=(height - 1) / 2.0,
            width=width,
            height=height,
        )

    @classmethod
    def from_paper(cls, params: PaperParams, cx: float, cy: float, width: int, height: int) -> Camera:
        """Build a camera from the paper's ``(R, t_x, t_y, eta, s)`` (§2.1).

        Raises:
            CameraError: ``eta`` or ``s`` is not positive (the camera would sit at or beyond
                infinity, or behind the subject).
        """
        if not (params.eta > 0 and params.s > 0):
            raise CameraError(
                f"eta and s must be positive to form a camera, got eta={params.eta}, s={params.s}"
            )
        t = np.array([params.tx, params.ty, 1.0 / params.eta])
        return cls(R=params.R, t=t, f=params.s / params.eta, cx=cx, cy=cy, width=width, height=height)

    def to_paper(self) -> PaperParams:
        """The paper's parametrization: ``eta = 1 / t_z``, ``s = f * eta`` (needs ``t_z > 0``)."""
        tz = float(self.t[2])
        if tz <= 0:
            raise CameraError(f"t_z must be positive for the (s, eta) form, got {tz}")
        eta = 1.0 / tz
        return PaperParams(R=self.R.copy(), tx=float(self.t[0]), ty=float(self.t[1]), eta=eta, s=self.f * eta)

    def replace(self, **changes: Any) -> Camera:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    # -- geometry -----------------------------------------------------------------------------

    @property
    def K(self) -> F64:
        """(3, 3) intrinsic matrix."""
        return np.array([[self.f, 0.0, self.cx], [0.0, self.f, self.cy], [0.0, 0.0, 1.0]])

    @property
    def centre(self) -> F64:
        """(3,) camera centre in world coordinates, ``-R^T t``."""
        centre: F64 = -self.R.T @ self.t
        return centre

    @property
    def optical_axis(self) -> F64:
        """(3,) unit viewing direction in world coordinates (+z_cam)."""
        axis: F64 = self.R[2].copy()
        return axis

    def to_camera_frame(self, points: ArrayLike) -> F64:
        """(N, 3) world points to camera coordinates ``R @ X + t``."""
        p = np.asarray(points, dtype=np.float64)
        return p @ self.R.T + self.t

    def project(self, points: ArrayLike) -> F64:
        """Pixel coordinates of (N, 3) world points, shape (N, 2).

        Points at or behind the camera (``X_cam[2] <= 0``) have no image: their rows are NaN.
        Use :meth:`depth` to test for that.
        """
        xc = self.to_camera_frame(points)
        z = xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 0, 1.0 / np.where(z > 0, z, 1.0), np.nan)
        u = self.f * xc[..., 0] * inv + self.cx
        v = self.f * xc[..., 1] * inv + self.cy
        return np.stack([u, v], axis=-1)

    def depth(self, points: ArrayLike) -> F64:
        """(N,) depth ``X_cam[2]`` of world points (positive in front of the camera)."""
        return self.to_camera_frame(points)[..., 2]

    def ray_directions(self, pixels: ArrayLike) -> F64:
        """(N, 3) unit world-space directions of the viewing rays through pixel coordinates."""
        px = np.asarray(pixels, dtype=np.float64)
        d_cam = np.stack(
            [
                (px[..., 0] - self.cx) / self.f,
                (px[..., 1] - self.cy) / self.f,
                np.ones(px.shape[:-1]),
            ],
            axis=-1,
        )
        d = d_cam @ self.R
        return d / np.linalg.norm(d, axis=-1, keepdims=True)  # type: ignore[no-any-return]

    def in_image(self, pixels: ArrayLike) -> NDArray[np.bool_]:
        """(N,) whether pixel coordinates lie inside the image (pixel centres at integers)."""
        px = np.asarray(pixels, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            return (
                (px[..., 0] >= -0.5)
                & (px[..., 0] <= self.width - 0.5)
                & (px[..., 1] >= -0.5)
                & (px[..., 1] <= self.height - 0.5)
            )

    def transformed(self, scale: float, rotation: ArrayLike, translation: ArrayLike) -> Camera:
        """The same camera expressed in a world changed by ``X' = scale * Q @ X + tau``.

        Images do not change: ``camera'.project(X') == camera.project(X)``.
        """
        Q = np.asarray(rotation, dtype=np.float64)
        tau = np.asarray(translation, dtype=np.float64)
        R_new = self.R @ Q.T
        t_new = scale * self.t - R_new @ tau
        return self.replace(R=R_new, t=t_new)

    # -- JSON ---------------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The camera as a ``facesynth/cameras@1`` entry."""
        return {
            "width": self.width,
            "height": self.height,
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "f": self.f,
            "cx": self.cx,
            "cy": self.cy,
        }

    @classmethod
    def from_json(cls, entry: object, where: str = "camera") -> Camera:
        """Parse a ``facesynth/cameras@1`` camera entry; ``cx, cy`` default to the image centre."""
        if not isinstance(entry, dict):
            raise FormatError(f"{where}: expected an object")
        try:
            width = int(entry["width"])
            height = int(entry["height"])
            R = np.asarray(entry["R"], dtype=np.float64)
            t = np.asarray(entry["t"], dtype=np.float64)
            f = float(entry["f"])
            cx = float(entry.get("cx", (width - 1) / 2.0))
            cy = float(entry.get("cy", (height - 1) / 2.0))
        except KeyError as exc:
            raise FormatError(f"{where}: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise FormatError(f"{where}: malformed field ({exc})") from None
        try:
            return cls(R=R, t=t, f=f, cx=cx, cy=cy, width=width, height=height)
        except CameraError as exc:
            raise CameraError(f"{where}: {exc}") from None

    def __repr__(self) -> str:
        c = self.centre
        return (
            f"Camera(f={self.f:.1f}, centre=[{c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f}], {self.width}x{self.height})"
        )
