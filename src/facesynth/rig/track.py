"""Performance capture (beyond the paper): a face's landmarks in one or more synchronised video
frames turned into the person's rig weights and the head's pose.

Each frame, from the 68 landmarks of the face in each view:

1. the head's pose: the rig's landmark vertices at the last frame's weights resected onto the
   marks of the view that sees most of them (OpenCV's iterative PnP, started from the last
   frame's pose), carried into the cameras' common frame;
2. then Gauss-Newton steps on the pose and the weights together over every view: the
   projection linearised about the current head (a small rotation, a shift, and
   ``J = dp/dX R_view R B`` for the rig's shapes at the landmark vertices), each step
   ``|J dx - r|^2 + ridge |w|^2 + smooth |w - w_last|^2`` by bounded least squares with ``w``
   in [0, 1] (``r`` the marks' residuals, all views stacked).

A take's first frame (or a frame the caller names) calibrates the neutral: the marks of a
relaxed face seldom fall exactly on the rig's neutral landmarks (another person, the detector's
own bias), so their offsets at the neutral, lifted onto the landmark vertices at their depth,
are taken off every frame after (each view its own: the detector's bias depends on the view).
This is also what lets an actor who is not the project's person drive the person's rig
(retargeting through the weights). Cameras whose placement is not known are placed at that
frame, each by resection of the rig's neutral (:func:`place_cameras`): the rig's frame at the
calibration frame is then the cameras' common frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.rig._photo_kernel import photo_rows
from facesynth.rig._qp_kernel import solve_box_qp
from facesynth.rig.model import PersonalRig
from facesynth.rig.photometric import (
    PhotometricOptions,
    SurfaceSamples,
    facing_cosines,
    grey_pyramid,
    sample_image,
)
from facesynth.rotation import rodrigues, rotation_angle_deg, skew
from facesynth.typing import F64

__all__ = ["FrameFit", "RigTracker", "TrackOptions", "place_cameras"]

# A marks' step this small (radians of the head's turn, centimetres of its shift, weight) ends a
# frame's steps: well below what 0.3 px of noise moves (0.03-0.06 of a weight, 0.3 degrees).
SETTLED_STEP = (1e-4, 1e-3, 1e-3)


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
        photometric: the photometric refinement after the marks' solve (None: off), which
            needs the frames and the rig's surface samples (:mod:`facesynth.rig.photometric`).
    """

    ridge: float = 0.005
    smooth: float = 0.01
    rounds: int = 5
    photometric: PhotometricOptions | None = None

    def __post_init__(self) -> None:
        if self.photometric is not None and not isinstance(self.photometric, PhotometricOptions):
            raise InputError(f"photometric: expected PhotometricOptions or None, got {self.photometric!r}")
        for name in ("ridge", "smooth"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name}: expected a non-negative number, got {v!r}")
        if not (isinstance(self.rounds, int) and 1 <= self.rounds <= 20):
            raise InputError(f"rounds: expected 1..20, got {self.rounds!r}")


@dataclass(frozen=True, eq=False)
class _Window:
    """A frame's grey levels, per blur (grey, d/dx, d/dy), over a window whose top-left pixel
    is ``origin`` (x, y) in the frame."""

    levels: list[tuple[F64, F64, F64]]
    origin: tuple[int, int]


@dataclass(frozen=True)
class FrameFit:
    """One frame's solve.

    Attributes:
        weights: (S,) the rig's weights, in its names' order.
        R: (3, 3) the head's rotation (rig frame to the cameras' frame; with one camera at the
            origin, to that camera's).
        t: (3,) its translation (cm).
        rms_px: the marks' reprojection error over every view.
        view_rms_px: (C,) each view's (NaN where a view had no marks).
        settled: whether every step's quadratic programme settled (False: a step stopped at
            its sweep cap, the frame's solve is approximate).
    """

    weights: F64
    R: F64
    t: F64
    rms_px: float
    view_rms_px: F64
    settled: bool = True


def _pnp(K: F64, X: F64, p: F64, guess: tuple[F64, F64] | None) -> tuple[F64, F64]:
    """(R, t) of ``X`` (N, 3) seen at ``p`` (N, 2) by intrinsics ``K`` (OpenCV's iterative PnP)."""
    if guess is not None:
        found, rvec, tvec = cv2.solvePnP(
            X, p, K, None, rvec=guess[0].copy(), tvec=guess[1].copy(), useExtrinsicGuess=True,
            flags=cv2.SOLVEPNP_ITERATIVE,
        )  # fmt: skip
    else:
        found, rvec, tvec = cv2.solvePnP(X, p, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    if not found:
        raise DegenerateDataError("points: the head's pose could not be found from these marks")
    return np.asarray(rvec, dtype=np.float64), np.asarray(tvec, dtype=np.float64)


def _intrinsics(camera: Camera) -> F64:
    return np.array([[camera.f, 0.0, camera.cx], [0.0, camera.f, camera.cy], [0.0, 0.0, 1.0]])


def _landmark_ids(rig: PersonalRig, landmark_vertices: ArrayLike) -> NDArray[np.int64]:
    """(L,) the marks' vertex ids, checked: 6 or more, all the rig's."""
    ids = np.asarray(landmark_vertices, dtype=np.int64).reshape(-1)
    if ids.size < 6 or ids.min() < 0 or ids.max() >= rig.n_vertices:
        raise InputError(f"landmark_vertices: expected 6 or more vertex ids of the rig, got {ids.size}")
    return ids


def place_cameras(
    rig: PersonalRig, landmark_vertices: ArrayLike, cameras: Sequence[Camera], points: ArrayLike
) -> list[Camera]:
    """The ``cameras`` (their intrinsics) placed about the rig's neutral by their views'
    ``points`` (C, L, 2) of one instant (a relaxed face): each camera's pose is that of the
    neutral resected onto its marks, so the rig's frame at that instant is the cameras' common
    frame (what :class:`RigTracker` then tracks the head in).

    Raises:
        InputError: ``points`` not (C, L, 2) for the C cameras.
        DegenerateDataError: a view with fewer than 6 marks.
    """
    ids = _landmark_ids(rig, landmark_vertices)
    if not cameras or not all(isinstance(c, Camera) for c in cameras):
        raise InputError("cameras: expected a non-empty sequence of Cameras")
    p = as_array(points, "points", (len(cameras), len(ids), 2))
    X = rig.neutral[ids]
    out = []
    for v, cam in enumerate(cameras):
        ok = np.all(np.isfinite(p[v]), axis=1)
        if ok.sum() < 6:
            raise DegenerateDataError(
                f"points: view {v} has {int(ok.sum())} usable marks; placing it needs 6"
            )
        rvec, tvec = _pnp(_intrinsics(cam), X[ok], p[v][ok], None)
        out.append(cam.replace(R=np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64), t=tvec.reshape(3)))
    return out


@dataclass
class RigTracker:
    """Frame-by-frame rig weights and head pose from landmarks in one or more views (the
    module's method).

    Args:
        rig: the person's rig.
        landmark_vertices: (L,) the rig's vertex of each mark (the template's ``landmarks68``).
        camera: the view's camera, or (C,) the synchronised views' cameras, placed in one frame
            (known, or :func:`place_cameras`); the head's pose is found in that frame (one
            camera at the origin, as :meth:`Camera.centred` or an identity pose: its own).
        options: the solve's weights.
        surface: points on the face for the photometric refinement (needed when
            ``options.photometric`` is set; :meth:`SurfaceSamples.draw`).
    """

    rig: PersonalRig
    landmark_vertices: NDArray[np.int64]
    camera: Camera | Sequence[Camera]
    options: TrackOptions = field(default_factory=TrackOptions)
    surface: SurfaceSamples | None = None

    def __post_init__(self) -> None:
        ids = _landmark_ids(self.rig, self.landmark_vertices)
        self.landmark_vertices = ids
        if isinstance(self.camera, Camera):
            cams = [self.camera]
        elif isinstance(self.camera, (list, tuple)):
            cams = list(self.camera)
        else:
            raise InputError(
                f"camera: expected a Camera or a sequence of Cameras, got {type(self.camera).__name__}"
            )
        if not cams or not all(isinstance(c, Camera) for c in cams):
            raise InputError("camera: expected a Camera or a non-empty sequence of Cameras")
        self._cams = cams
        neutral = self.rig.neutral[ids]
        # Each view's neutral landmarks (its calibration's offsets taken off).
        self._base = np.repeat(neutral[None], len(cams), axis=0)
        self._B = self.rig.deltas[:, ids]  # (S, L, 3)
        self._w = np.zeros(len(self.rig.names))
        self._pose_last: tuple[F64, F64] | None = None
        if self.options.photometric is not None and self.surface is None:
            raise InputError("surface: the photometric refinement needs the rig's surface samples")
        if self.surface is not None and (
            not isinstance(self.surface, SurfaceSamples)
            or self.surface.deltas.shape[0] != len(self.rig.names)
        ):
            raise InputError("surface: expected SurfaceSamples drawn on this rig (SurfaceSamples.draw)")
        # Per view: each sample's reference grey level at each blur, and whether it was seen.
        self._photo_ref: list[list[F64]] = []
        self._photo_seen: list[NDArray[np.bool_]] = []
        if self.surface is not None:
            # The samples as the compiled rows read them (each sample's motion contiguous),
            # and the rows' buffers.
            n_samples, S = len(self.surface.points), len(self.rig.names)
            self._surf_points = np.ascontiguousarray(self.surface.points, dtype=np.float64)
            self._surf_deltas = np.ascontiguousarray(self.surface.deltas.transpose(1, 2, 0), dtype=np.float64)
            self._surf_normals = np.ascontiguousarray(self.surface.normals, dtype=np.float64)
            self._rows = np.empty((n_samples, 6 + S))
            self._res = np.empty(n_samples)
            self._which = np.empty(n_samples, dtype=np.int64)

    @property
    def n_views(self) -> int:
        """How many views each frame's points come from."""
        return len(self._cams)

    def reset(self) -> None:
        """Forget the last frame (the next frame starts from the neutral, no pose)."""
        self._w = np.zeros(len(self.rig.names))
        self._pose_last = None

    def _marks(self, points: ArrayLike) -> tuple[F64, NDArray[np.bool_]]:
        """(C, L, 2) points and (C, L) which are usable, from (L, 2) (one view) or (C, L, 2)."""
        L = len(self.landmark_vertices)
        try:
            a = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("points: expected (L, 2) or (C, L, 2) numbers (pixels)") from None
        if a.ndim == 2 and self.n_views == 1:
            a = a[None]
        p = as_array(a, "points", (self.n_views, L, 2))
        ok = np.all(np.isfinite(p), axis=2)
        if ok.sum() < 6:
            raise DegenerateDataError(f"points: {int(ok.sum())} usable marks; a frame needs 6 or more")
        return p, ok

    def _pose(self, X: F64, p: F64, ok: NDArray[np.bool_]) -> tuple[F64, F64]:
        """The head's (R, t) in the cameras' frame: resected in the view with most marks (from
        the last frame's pose), then carried out of that camera's frame."""
        v = int(np.argmax(ok.sum(axis=1)))
        if ok[v].sum() < 6:
            raise DegenerateDataError("points: no view has the 6 marks a head's pose needs")
        cam = self._cams[v]
        guess = None
        if self._pose_last is not None:
            R0, t0 = self._pose_last
            guess = (
                np.asarray(cv2.Rodrigues(cam.R @ R0)[0], dtype=np.float64),
                (cam.R @ t0 + cam.t).reshape(3, 1),
            )
        rvec, tvec = _pnp(_intrinsics(cam), X[v][ok[v]], p[v][ok[v]], guess)
        R_cam = np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64)
        return cam.R.T @ R_cam, cam.R.T @ (tvec.reshape(3) - cam.t)

    @staticmethod
    def _project(cam: Camera, R: F64, t: F64, X: F64) -> tuple[F64, F64, F64]:
        """Pixels (L, 2) of the rig-frame points ``X`` under head pose (R, t) in ``cam``, d pixel /
        d X_cam (L, 2, 3), and the points in the cameras' frame (L, 3)."""
        Xw = X @ R.T + t
        c = Xw @ cam.R.T + cam.t
        z = c[:, 2]
        f = cam.f
        px = np.stack([f * c[:, 0] / z + cam.cx, f * c[:, 1] / z + cam.cy], axis=1)
        D = np.zeros((len(c), 2, 3))
        D[:, 0, 0] = D[:, 1, 1] = f / z
        D[:, 0, 2] = -f * c[:, 0] / z**2
        D[:, 1, 2] = -f * c[:, 1] / z**2
        return px, D, Xw

    def _mark_rows(self, p: F64, ok: NDArray[np.bool_], R: F64, t: F64, w: F64) -> tuple[F64, F64]:
        """The marks' Jacobian (2M, 6 + S) over every view (rotation, shift, weights) and their
        residuals (2M,), linearised about the pose (R, t) and weights ``w``."""
        S = len(w)
        rows, res = [], []
        RB = (self._B @ R.T).transpose(1, 2, 0)  # (L, 3, S) the shapes turned with the head
        for v, cam in enumerate(self._cams):
            if not ok[v].any():
                continue
            X = self._base[v] + np.tensordot(w, self._B, axes=1)
            px, D, Xw = self._project(cam, R, t, X)
            DR = D @ cam.R  # d pixel / d X in the cameras' frame
            # d Xw / d omega = -[R X]x ; d Xw / d tau = I ; d Xw / d w_s = R B_s
            # Batched matrix products (a three-operand einsum took 6x as long).
            J_rot = (DR @ -skew(Xw - t))[ok[v]].reshape(-1, 3)
            J_t = DR[ok[v]].reshape(-1, 3)
            J_w = (DR @ RB)[ok[v]].reshape(-1, S)
            rows.append(np.hstack([J_rot, J_t, J_w]))
            res.append((p[v] - px)[ok[v]].reshape(-1))
        return np.vstack(rows), np.concatenate(res)

    def _step(
        self, J: F64, r: F64, scale: float, R: F64, t: F64, w: F64, w_last: F64, free: bool
    ) -> tuple[F64, F64, F64, bool]:
        """One Gauss-Newton step from rows ``J``, ``r``: the normal equations' box-constrained
        quadratic from the current pose (a zero step) and weights, the ridge and the smoothing
        (relative to ``scale``, the marks' mean squared motion per shape) on the weights' block."""
        opts = self.options
        S = len(w)
        lo = np.concatenate([np.full(6, -np.inf), np.zeros(S)])
        hi = np.concatenate([np.full(6, np.inf), np.ones(S) if free else np.zeros(S)])
        G = J.T @ J
        G[6:, 6:] += (opts.ridge + opts.smooth) * scale * np.eye(S)
        h = J.T @ (r + J[:, 6:] @ w)
        h[6:] += opts.smooth * scale * w_last
        start = np.concatenate([np.zeros(6), w])
        step = solve_box_qp(G, h, lo, hi, start)
        x = step.x
        return rodrigues(x[:3]) @ R, t + x[3:6], x[6:], step.settled

    def _steps(
        self, p: F64, ok: NDArray[np.bool_], R: F64, t: F64, w: F64, w_last: F64, rounds: int, free: bool
    ) -> tuple[F64, F64, F64, bool]:
        """Gauss-Newton steps on the pose (and, if ``free``, the weights) over every view's marks,
        at most ``rounds``: they stop early once a step has moved nothing by more than
        :data:`SETTLED_STEP` (the steps shrink about a hundredfold each; on a rig's own marks
        the fourth is 1e-6 of a weight)."""
        settled = True
        for _ in range(rounds):
            J, r = self._mark_rows(p, ok, R, t, w)
            J_w = J[:, 6:]
            scale = float(np.mean(np.sum(J_w * J_w, axis=0))) or 1.0
            R_new, t_new, w_new, done = self._step(J, r, scale, R, t, w, w_last, free)
            settled = settled and done
            turn = np.radians(rotation_angle_deg(R_new, R))
            moved = (
                float(turn),
                float(np.max(np.abs(t_new - t))),
                float(np.max(np.abs(w_new - w), initial=0.0)),
            )
            R, t, w = R_new, t_new, w_new
            if all(m < tol for m, tol in zip(moved, SETTLED_STEP, strict=True)):
                break
        return R, t, w, settled

    def _photo_rows(self, v: int, level: int, pyramid: _Window, R: F64, t: F64, w: F64) -> tuple[F64, F64]:
        """View ``v``'s photometric rows at blur ``level``: per sample facing the camera (now and
        at the calibration), its reference grey level minus the frame's, and the frame's
        gradient through the projection and the sample's motion; Cauchy-weighted, times the
        term's weight (:mod:`facesynth.rig.photometric`)."""
        assert self.options.photometric is not None
        po = self.options.photometric
        cam = self._cams[v]
        grey, gx, gy = pyramid.levels[level]
        ox, oy = pyramid.origin  # the window's pixels: the principal point shifted
        n = photo_rows(
            self._surf_points, self._surf_deltas, self._surf_normals, w, R, t,
            np.ascontiguousarray(cam.R, dtype=np.float64), np.ascontiguousarray(cam.t, dtype=np.float64),
            float(cam.f), float(cam.cx - ox), float(cam.cy - oy), grey, gx, gy, self._photo_ref[v][level],
            self._photo_seen[v], float(po.min_facing), self._rows, self._res, self._which,
        )  # fmt: skip
        if n == 0:
            return np.zeros((0, 6 + len(w))), np.zeros(0)
        J, r = self._rows[:n], self._res[:n]
        # Rows times the square root of the Cauchy weight 1 / (1 + (r / c)^2): a residual far
        # past c (teeth showing, a fold) hardly counts. c follows the residuals' spread (their
        # median absolute deviation), floored: tight on a render, looser on a real take.
        spread = float(np.median(np.abs(r - np.median(r))))
        c = max(po.robust, po.robust_mads * spread)
        root = po.weight / np.sqrt(1.0 + (r / c) ** 2)
        return J * root[:, None], r * root

    def _refine(
        self, p: F64, ok: NDArray[np.bool_], images: list[_Window | None], R: F64, t: F64, w: F64,
        w_last: F64,
    ) -> tuple[F64, F64, F64, bool]:  # fmt: skip
        """The photometric refinement: at each blur, coarse to fine, Gauss-Newton steps on the
        marks (down-weighted) and every view's surface samples together."""
        po = self.options.photometric
        assert po is not None
        settled = True
        for level in range(len(po.blurs_px)):
            for _ in range(po.steps):
                Jm, rm = self._mark_rows(p, ok, R, t, w)
                J_w = Jm[:, 6:]
                scale = float(np.mean(np.sum(J_w * J_w, axis=0))) or 1.0
                rows, res = [Jm * po.marks_weight], [rm * po.marks_weight]
                for v, pyramid in enumerate(images):
                    if pyramid is not None and self._photo_seen[v].any():
                        Jp, rp = self._photo_rows(v, level, pyramid, R, t, w)
                        rows.append(Jp)
                        res.append(rp)
                if sum(len(r) for r in res[1:]) == 0:
                    return R, t, w, settled  # no sample seen: the marks' solve stands as it is
                R, t, w, done = self._step(np.vstack(rows), np.concatenate(res), scale, R, t, w, w_last, True)
                settled = settled and done
        return R, t, w, settled

    def _errors(self, p: F64, ok: NDArray[np.bool_], R: F64, t: F64, w: F64) -> tuple[float, F64]:
        sq = []
        view = np.full(self.n_views, np.nan)
        for v, cam in enumerate(self._cams):
            if not ok[v].any():
                continue
            X = self._base[v] + np.tensordot(w, self._B, axes=1)
            d2 = np.sum((p[v] - self._project(cam, R, t, X)[0])[ok[v]] ** 2, axis=1)
            view[v] = float(np.sqrt(np.mean(d2)))
            sq.append(d2)
        return float(np.sqrt(np.mean(np.concatenate(sq)))), view

    def _views(self, images: Sequence[NDArray[Any] | None] | None) -> list[NDArray[Any] | None] | None:
        """The frame's images, one a view, checked against their cameras (None: no refinement
        this frame)."""
        if self.options.photometric is None or images is None:
            return None
        views = list(images)
        if len(views) != self.n_views:
            raise InputError(
                f"images: expected a sequence of one image a view ({self.n_views}), got {len(views)}"
            )
        for v, im in enumerate(views):
            if im is None:
                continue
            shape = np.shape(im)
            cam = self._cams[v]
            if len(shape) not in (2, 3) or tuple(shape[:2]) != (cam.height, cam.width):
                raise InputError(
                    f"images[{v}]: expected a {cam.width}x{cam.height} image (its camera's), got {shape}"
                )
        return views

    def _pyramids(self, views: list[NDArray[Any] | None], R: F64, t: F64, w: F64) -> list[_Window | None]:
        """Each view's blurred grey images and gradients over a window about where its seen
        samples project at the pose (R, t) and weights ``w`` (the marks' solve): the samples'
        box widened by a quarter of its size and 8 pixels (how far the refinement may move
        them), then by the blur's support (so the values there are the whole frame's). The
        whole frame at 640x480 cost 15 ms of the refinement's 40."""
        po = self.options.photometric
        assert po is not None
        X = self._surf_points + self._surf_deltas @ w
        out: list[_Window | None] = []
        for v, im in enumerate(views):
            cam = self._cams[v]
            seen = self._photo_seen[v]
            if im is None or not seen.any():
                out.append(None)
                continue
            px = self._project(cam, R, t, X[seen])[0]
            lo, hi = px.min(axis=0), px.max(axis=0)
            margin = 0.25 * float(np.max(hi - lo)) + 8.0 + 4.0 * max(po.blurs_px) + 2.0
            size = np.array([cam.width, cam.height])
            start = np.clip(np.floor(lo - margin), 0, size - 2).astype(int)
            stop = np.maximum(np.clip(np.ceil(hi + margin) + 1, 0, size).astype(int), start + 2)
            x0, y0, x1, y1 = int(start[0]), int(start[1]), int(stop[0]), int(stop[1])
            out.append(_Window(grey_pyramid(im, po.blurs_px, (x0, y0, x1, y1)), (x0, y0)))
        return out

    def calibrate(self, points: ArrayLike, images: Sequence[NDArray[Any] | None] | None = None) -> float:
        """Take ``points`` ((L, 2), or (C, L, 2) for C views) as the neutral face: the marks'
        offsets from the rig's neutral landmarks there (each view's) are taken off every frame
        after. With the photometric refinement on, ``images`` (one a view) give
        the surface samples' reference look. Returns the offsets' RMS (pixels)."""
        views = self._views(images)
        if self.options.photometric is not None and views is None:
            raise InputError("images: the photometric refinement calibrates on the frame's images too")
        p, ok = self._marks(points)
        self.reset()
        neutral = self.rig.neutral[self.landmark_vertices]
        self._base = np.repeat(neutral[None], self.n_views, axis=0)
        R, t = self._pose(self._base, p, ok)
        w = np.zeros(len(self.rig.names))
        R, t, _, _ = self._steps(p, ok, R, t, w, w, self.options.rounds, free=False)
        sq = []
        for v, cam in enumerate(self._cams):
            px, _, Xw = self._project(cam, R, t, neutral)
            r = np.where(ok[v][:, None], p[v] - px, 0.0)
            # The offset lifted to the landmark's depth, across the viewing ray, into the rig's frame.
            depth = (Xw @ cam.R.T + cam.t)[:, 2]
            lift = np.concatenate([r * (depth / cam.f)[:, None], np.zeros((len(r), 1))], axis=1)
            self._base[v] = neutral + lift @ cam.R @ R
            sq.append(np.sum(r[ok[v]] ** 2, axis=1))
        if views is not None:
            assert self.surface is not None
            assert self.options.photometric is not None
            blurs = self.options.photometric.blurs_px
            pyramids = [None if im is None else grey_pyramid(im, blurs) for im in views]
            self._photo_ref, self._photo_seen = [], []
            for v, cam in enumerate(self._cams):
                px, _, _ = self._project(cam, R, t, self.surface.points)
                inside = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height)
                cos = facing_cosines(self.surface, cam, R, t, self.surface.points)
                pyr = pyramids[v]
                seen = inside & (cos > self.options.photometric.min_facing) & (pyr is not None)
                self._photo_seen.append(seen)
                self._photo_ref.append([] if pyr is None else [sample_image(g, px) for g, _, _ in pyr])
        self.reset()
        return float(np.sqrt(np.mean(np.concatenate(sq))))

    def fit(self, points: ArrayLike, images: Sequence[NDArray[Any] | None] | None = None) -> FrameFit:
        """The weights and pose of one frame's ``points`` ((L, 2) pixels for one view, (C, L, 2)
        for C views; NaN rows, or a view all NaN, left out), starting from (and smoothed toward)
        the last frame's: Gauss-Newton steps on the pose (a small rotation and a shift) and the
        weights together, the weights bounded to [0, 1]; then, with the photometric refinement
        on and the frame's ``images`` given (one a view, None for a view without), the surface
        samples' look refines both."""
        views = self._views(images)
        p, ok = self._marks(points)
        w_last = self._w.copy()
        X = self._base + np.tensordot(w_last, self._B, axes=1)[None]
        R, t = self._pose(X, p, ok)
        R, t, w, settled = self._steps(p, ok, R, t, w_last.copy(), w_last, self.options.rounds, free=True)
        if views is not None and self._photo_ref:
            pyramids = self._pyramids(views, R, t, w)
            R, t, w, refined = self._refine(p, ok, pyramids, R, t, w, w_last)
            settled = settled and refined
        rms, view = self._errors(p, ok, R, t, w)
        self._w = w
        self._pose_last = (R, t)
        return FrameFit(weights=w, R=R, t=t, rms_px=rms, view_rms_px=view, settled=settled)
