"""Performance capture (beyond the paper): a face's landmarks in a video frame turned into the
person's rig weights and the head's pose.

Each frame, from the 68 landmarks of a photograph of the face:

1. the head's pose: the rig's landmark vertices at the last frame's weights resected onto the
   marks (OpenCV's iterative PnP, started from the last frame's pose);
2. then Gauss-Newton steps on the pose and the weights together: the projection linearised
   about the current head (a small rotation, a shift, and ``J = dp/dX R B`` for the rig's
   shapes at the landmark vertices), each step ``|J dx - r|^2 + ridge |w|^2 + smooth
   |w - w_last|^2`` by bounded least squares with ``w`` in [0, 1] (``r`` the marks'
   residuals).

A take's first frame (or a frame the caller names) calibrates the neutral: the marks of a
relaxed face seldom fall exactly on the rig's neutral landmarks (another person, the detector's
own bias), so their offsets at the neutral, lifted onto the landmark vertices at their depth,
are taken off every frame after. This is also what lets an actor who is not the project's
person drive the person's rig (retargeting through the weights).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.rig._qp_kernel import solve_box_qp
from facesynth.rig.model import PersonalRig
from facesynth.rotation import rodrigues, skew
from facesynth.typing import F64

__all__ = ["FrameFit", "RigTracker", "TrackOptions"]


@dataclass(frozen=True)
class TrackOptions:
    """How :class:`RigTracker` solves a frame.

    Attributes:
        ridge: pull of every weight toward 0, relative to the mean squared pixel motion of a
            shape at full weight over the marks. Measured on a rig's own marks (0.3 px noise,
            six shapes active, the head turning 20 degrees; tests/rig/test_track.py): 0.02
            gave a mean weight error of 0.12, 0.005 0.05, 0.001 0.03 (and the head 0.5 degrees
            off in each); the smaller, the more the shapes that move the same marks trade
            weight in real video.
        smooth: pull toward the last frame's weights, on the same scale (temporal smoothing;
            0.05 cost that sequence 0.04 of weight, its motion being fast).
        rounds: Gauss-Newton steps a frame.
    """

    ridge: float = 0.005
    smooth: float = 0.01
    rounds: int = 5

    def __post_init__(self) -> None:
        for name in ("ridge", "smooth"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name}: expected a non-negative number, got {v!r}")
        if not (isinstance(self.rounds, int) and 1 <= self.rounds <= 20):
            raise InputError(f"rounds: expected 1..20, got {self.rounds!r}")


@dataclass(frozen=True)
class FrameFit:
    """One frame's solve.

    Attributes:
        weights: (S,) the rig's weights, in its names' order.
        R: (3, 3) the head's rotation (rig frame to camera).
        t: (3,) its translation (cm).
        rms_px: the marks' reprojection error.
        settled: whether every step's quadratic programme settled (False: a step stopped at
            its sweep cap, the frame's solve is approximate).
    """

    weights: F64
    R: F64
    t: F64
    rms_px: float
    settled: bool = True


@dataclass
class RigTracker:
    """Frame-by-frame rig weights and head pose from landmarks (the module's method).

    Args:
        rig: the person's rig.
        landmark_vertices: (L,) the rig's vertex of each mark (the template's ``landmarks68``).
        camera: the video's intrinsics (its pose is not used).
        options: the solve's weights.
    """

    rig: PersonalRig
    landmark_vertices: NDArray[np.int64]
    camera: Camera
    options: TrackOptions = field(default_factory=TrackOptions)

    def __post_init__(self) -> None:
        ids = np.asarray(self.landmark_vertices, dtype=np.int64).reshape(-1)
        if ids.size < 6 or ids.min() < 0 or ids.max() >= self.rig.n_vertices:
            raise InputError(f"landmark_vertices: expected 6 or more vertex ids of the rig, got {ids.size}")
        self.landmark_vertices = ids
        self._base = self.rig.neutral[ids].copy()
        self._B = self.rig.deltas[:, ids]  # (S, L, 3)
        self._K = np.array(
            [[self.camera.f, 0.0, self.camera.cx], [0.0, self.camera.f, self.camera.cy], [0.0, 0.0, 1.0]]
        )
        self._w = np.zeros(len(self.rig.names))
        self._rvec: F64 | None = None
        self._tvec: F64 | None = None

    def reset(self) -> None:
        """Forget the last frame (the next frame starts from the neutral, no pose)."""
        self._w = np.zeros(len(self.rig.names))
        self._rvec = self._tvec = None

    def _marks(self, points: ArrayLike) -> tuple[F64, NDArray[np.bool_]]:
        p = as_array(points, "points", (len(self.landmark_vertices), 2))
        ok = np.all(np.isfinite(p), axis=1)
        if ok.sum() < 6:
            raise DegenerateDataError(f"points: {int(ok.sum())} usable marks; a frame needs 6 or more")
        return p, ok

    def _pose(self, X: F64, p: F64, ok: NDArray[np.bool_]) -> tuple[F64, F64]:
        if self._rvec is not None and self._tvec is not None:
            found, rvec, tvec = cv2.solvePnP(
                X[ok],
                p[ok],
                self._K,
                None,
                rvec=self._rvec.copy(),
                tvec=self._tvec.copy(),
                useExtrinsicGuess=True,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )
        else:
            found, rvec, tvec = cv2.solvePnP(X[ok], p[ok], self._K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        if not found:
            raise DegenerateDataError("points: the head's pose could not be found from these marks")
        self._rvec = np.asarray(rvec, dtype=np.float64)
        self._tvec = np.asarray(tvec, dtype=np.float64)
        R, _ = cv2.Rodrigues(rvec)
        return np.asarray(R, dtype=np.float64), np.asarray(tvec, dtype=np.float64).reshape(3)

    def _project(self, R: F64, t: F64, X: F64) -> tuple[F64, F64]:
        """Pixels (L, 2) of ``X`` and d pixel / d X_cam (L, 2, 3)."""
        c = X @ R.T + t
        z = c[:, 2]
        f = self.camera.f
        px = np.stack([f * c[:, 0] / z + self.camera.cx, f * c[:, 1] / z + self.camera.cy], axis=1)
        D = np.zeros((len(c), 2, 3))
        D[:, 0, 0] = D[:, 1, 1] = f / z
        D[:, 0, 2] = -f * c[:, 0] / z**2
        D[:, 1, 2] = -f * c[:, 1] / z**2
        return px, D

    def calibrate(self, points: ArrayLike) -> float:
        """Take ``points`` (L, 2) as the neutral face: the marks' offsets from the rig's neutral
        landmarks there are taken off every frame after. Returns the offsets' RMS (pixels)."""
        p, ok = self._marks(points)
        self.reset()
        self._base = self.rig.neutral[self.landmark_vertices].copy()
        R, t = self._pose(self._base, p, ok)
        px, _ = self._project(R, t, self._base)
        r = np.where(ok[:, None], p - px, 0.0)
        # The offset lifted to the landmark's depth, across the viewing ray, into the rig's frame.
        depth = (self._base @ R.T + t)[:, 2]
        lift = np.concatenate([r * (depth / self.camera.f)[:, None], np.zeros((len(r), 1))], axis=1)
        self._base = self._base + lift @ R
        self.reset()
        return float(np.sqrt(np.mean(np.sum(r[ok] ** 2, axis=1))))

    def fit(self, points: ArrayLike) -> FrameFit:
        """The weights and pose of one frame's ``points`` ((L, 2) pixels; NaN rows left out),
        starting from (and smoothed toward) the last frame's: Gauss-Newton steps on the pose
        (a small rotation and a shift) and the weights together, the weights bounded to [0, 1]."""
        p, ok = self._marks(points)
        opts = self.options
        w_last = self._w.copy()
        w = w_last.copy()
        S = len(w)
        X = self._base + np.tensordot(w, self._B, axes=1)
        R, t = self._pose(X, p, ok)
        settled = True
        lo = np.concatenate([np.full(6, -np.inf), np.zeros(S)])
        hi = np.concatenate([np.full(6, np.inf), np.ones(S)])
        for _ in range(opts.rounds):
            X = self._base + np.tensordot(w, self._B, axes=1)
            px, D = self._project(R, t, X)
            # d Xcam / d omega = -[R X]x ; d Xcam / d tau = I ; d Xcam / d w_s = R B_s
            J_rot = np.einsum("lij,ljk->lik", D, -skew(X @ R.T))[ok].reshape(-1, 3)
            J_t = D[ok].reshape(-1, 3)
            J_w = np.einsum("lij,jk,slk->lis", D, R, self._B)[ok].reshape(-1, S)
            J = np.hstack([J_rot, J_t, J_w])
            r = (p - px)[ok].reshape(-1)
            scale = float(np.mean(np.sum(J_w * J_w, axis=0))) or 1.0
            # The normal equations' box-constrained quadratic, from the current pose (a zero
            # step) and weights; the ridge and the smoothing act on the weights' block only.
            G = J.T @ J
            G[6:, 6:] += (opts.ridge + opts.smooth) * scale * np.eye(S)
            h = J.T @ (r + J_w @ w)
            h[6:] += opts.smooth * scale * w_last
            step = solve_box_qp(G, h, lo, hi, np.concatenate([np.zeros(6), w]))
            settled = settled and step.settled
            x = step.x
            omega, tau, w = x[:3], x[3:6], x[6:]
            R = rodrigues(omega) @ R
            t = t + tau
        X = self._base + np.tensordot(w, self._B, axes=1)
        px, _ = self._project(R, t, X)
        rms = float(np.sqrt(np.mean(np.sum((p - px)[ok] ** 2, axis=1))))
        self._w = w
        self._rvec = np.asarray(cv2.Rodrigues(R)[0], dtype=np.float64)
        self._tvec = t.reshape(3, 1).copy()
        return FrameFit(weights=w, R=R, t=t, rms_px=rms, settled=settled)
