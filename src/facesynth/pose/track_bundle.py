"""Cameras adjusted to feature tracks and marks together (beyond the paper).

The pose stage's cameras come from detected landmarks held near the template's shape
(:func:`facesynth.pose.recover_photo_pose`); :func:`refine_with_tracks` adjusts them to the
feature tracks of :func:`facesynth.pose.tracks.find_tracks` as well: a bundle adjustment of
Eq. (1)'s reprojection error over every camera, every track point and every marked point, with
no shape prior (thousands of tracks on the real surface determine the depth of the face that the
landmarks could not). Measured on 16 renders of the LPS scan: the landmark cameras' relative
rotations were up to 13 deg off and their shared focal length 1218 px against the true 1000;
adjusted to 400 tracks, 0.35 deg and 996 px.

**Solver.** Levenberg–Marquardt (Marquardt's diagonal damping) on the normal equations reduced
to the camera unknowns by the Schur complement of the 3x3 point blocks (Triggs et al. 2000,
*Bundle adjustment — a modern synthesis*, §6), with iteratively reweighted Huber weights. The
reduced system is small (8 unknowns a photograph at most) and solved exactly at every step;
scipy's trust-region solvers either cannot hold the full system densely or, iterating on it
(LSMR), barely move from a start 10 degrees off in 100 evaluations.

**Camera models.** Each photograph's rotation, translation and focal length are functions of
the unknowns ``theta`` through a linear map ``D`` (8 rows a photograph: rotation, translation,
log focal length, radial distortion) at the current state:

* per photograph: its own pose; focal lengths per group (one for all, one per camera name, or
  known);
* a fixed rig (``rig=True``, several expressions): photograph ``V`` of expression ``e`` is
  ``R = R_V R_e``, ``t = R_V t_e + t_V``: one pose per rig camera relative to a reference camera
  and one head pose per expression (:mod:`facesynth.pose.session`'s ``"fixed-rig"``).

The similarity gauge (each expression's world is only determined up to one) is left to the
damping and removed afterwards: each expression's solution is moved by the similarity that puts
its marked points back onto the starting ones (the template's frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.linalg
import scipy.sparse
from numpy.typing import NDArray

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import DegenerateDataError, InputError
from facesynth.geometry import similarity_align
from facesynth.pose.tracks import FeatureTracks
from facesynth.rotation import rodrigues, skew
from facesynth.typing import F64, I64

__all__ = ["TrackBundleOptions", "TrackBundleResult", "TrackedExpression", "refine_with_tracks"]

TrackFocal = Literal["shared", "per-camera", "fixed"]

# Fewer tracks than this in an expression say nothing reliable about its cameras.
MIN_TRACKS = 30
# Two photographs leave the angle between them trading off against the depth of the face (the
# bas-relief ambiguity, Szeliski and Kang 1997), which the tracks cannot settle through a long
# lens and which the landmarks' solution settles with the template's depth. Measured on UTwente
# subject1 from two views: held-out PSNR 29.3 dB with the landmarks' cameras, 25.7 dB adjusted
# to 485 tracks (26.8 dB with the focal length held).
MIN_PHOTOS = 3
# When the tracks determine a focal length less well than this (relative standard deviation,
# first order), the cameras are kept as they were.
MAX_FOCAL_STD = 0.05


@dataclass(frozen=True)
class TrackBundleOptions:
    """How :func:`refine_with_tracks` solves.

    Attributes:
        focal: ``"shared"`` (one unknown focal length for every photograph), ``"per-camera"``
            (one per camera name, shared by the expressions) or ``"fixed"`` (kept).
        rig: the photographs named alike in different expressions are one camera of a fixed
            rig (see the module's docstring).
        k1: also estimate each camera's (by name) radial distortion, OpenCV's ``k1``: pixels
            ``c + f n (1 + k1 |n|^2)`` for the normalised image point ``n``. A lens's barrel
            distortion, left out, is taken for perspective and lengthens the focal length
            (the UTwente rig: k1 about -0.17, focal lengths 20 % long).
        track_sigma_px, mark_sigma_px: the standard deviation of a track's and of a mark's
            position, per 1024 pixels of the photograph's longer side (a SIFT feature is found
            to a fraction of a pixel; a detected landmark slides by a pixel or two with the
            view). Residuals are weighed by their inverse.
        huber: the robust loss's threshold, in those standard deviations.
        outlier_sigmas: after a first solution, observations reprojecting worse than this many
            standard deviations are dropped and the solution repeated.
        start_px: tracks reprojecting worse than this (per 1024 pixels) when triangulated with
            the starting cameras are left out from the start.
        max_iterations: LM steps, each pass.
    """

    focal: TrackFocal = "shared"
    rig: bool = False
    k1: bool = False
    track_sigma_px: float = 0.5
    mark_sigma_px: float = 2.0
    huber: float = 2.0
    outlier_sigmas: float = 5.0
    start_px: float = 30.0
    max_iterations: int = 60

    def __post_init__(self) -> None:
        if self.focal not in ("shared", "per-camera", "fixed"):
            raise InputError(f"focal: expected 'shared', 'per-camera' or 'fixed', got {self.focal!r}")
        for name in ("track_sigma_px", "mark_sigma_px", "huber", "outlier_sigmas", "start_px"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a positive number, got {value!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations > 0):
            raise InputError(f"max_iterations: expected a positive integer, got {self.max_iterations!r}")


@dataclass(frozen=True, eq=False)
class TrackedExpression:
    """One expression's starting cameras, marks and feature tracks.

    Attributes:
        cameras: the pose stage's solution (cameras and the marked points, template frame).
        annotations: the marks it was solved from (their ``"pose"`` points are used).
        tracks: the expression's feature tracks over its photographs.
    """

    cameras: CameraSet
    annotations: Annotations
    tracks: FeatureTracks


@dataclass(frozen=True, eq=False)
class TrackBundleResult:
    """The adjusted cameras and what the adjustment measured.

    Attributes:
        cameras: expression -> its adjusted cameras and marked points (template frame).
        tracks: expression -> tracks used (after outliers were dropped).
        track_rms_px, mark_rms_px: expression -> (before, after) RMS reprojection error of the
            tracks' and of the marks' observations, pixels.
        focal_px: expression -> view -> (before, after) focal length.
        iterations: LM steps taken, both passes.
        dropped: observations dropped as outliers.
        notes: what was not done, and why.
        focal_std: focal group -> the first-order relative standard deviation of its focal
            length given the tracks; above :data:`MAX_FOCAL_STD` the cameras are kept as they
            were.
        k1: expression -> view -> the radial distortion coefficient found (``options.k1``);
            the cameras are then pinholes for the undistorted photographs.
    """

    cameras: dict[str, CameraSet]
    tracks: dict[str, int]
    track_rms_px: dict[str, tuple[float, float]]
    mark_rms_px: dict[str, tuple[float, float]]
    focal_px: dict[str, dict[str, tuple[float, float]]]
    iterations: int
    dropped: int
    notes: list[str] = field(default_factory=list)
    focal_std: dict[str, float] = field(default_factory=dict)
    k1: dict[str, dict[str, float]] = field(default_factory=dict)


# Unknowns of one photograph the camera models map onto: rotation (3), translation (3), log f, k1.
PER_PHOTO = 8

# --------------------------------------------------------------------------------------------
# Camera models: the photographs' (R, t, f) as functions of theta, and D = d(photo)/d theta.


class _Lens:
    """The photographs' focal lengths (log f per free group, or fixed) and, optionally, one
    radial distortion coefficient per group of camera names (0 where not estimated)."""

    def __init__(self, f0: F64, groups: list[str] | None, k1_groups: list[str] | None) -> None:
        self.f = f0.copy()
        self.free = groups is not None
        self.names: tuple[str, ...] = ()
        self.index = np.zeros(len(f0), dtype=np.int64)
        self.value = np.zeros(0)
        if groups is not None:
            self.names = tuple(dict.fromkeys(groups))
            self.index = np.array([self.names.index(g) for g in groups], dtype=np.int64)
            # Each group starts at the geometric mean of its photographs' focal lengths.
            self.value = np.array(
                [np.exp(np.mean(np.log(f0[self.index == g]))) for g in range(len(self.names))]
            )
        self.k1_names: tuple[str, ...] = ()
        self.k1_index = np.zeros(len(f0), dtype=np.int64)
        self.k1_value = np.zeros(0)
        if k1_groups is not None:
            self.k1_names = tuple(dict.fromkeys(k1_groups))
            self.k1_index = np.array([self.k1_names.index(g) for g in k1_groups], dtype=np.int64)
            self.k1_value = np.zeros(len(self.k1_names))

    @property
    def n_focal(self) -> int:
        return len(self.value)

    @property
    def n(self) -> int:
        return len(self.value) + len(self.k1_value)

    def focal(self) -> F64:
        return self.value[self.index] if self.free else self.f

    def k1(self) -> F64:
        return self.k1_value[self.k1_index] if len(self.k1_value) else np.zeros(len(self.f))

    def apply(self, step: F64) -> None:
        if self.free:
            self.value = self.value * np.exp(step[: self.n_focal])
        self.k1_value = self.k1_value + step[self.n_focal :]

    def fill(self, D: F64, offset: int) -> None:
        rows = PER_PHOTO * np.arange(len(self.f))
        if self.free:
            D[rows + 6, offset + self.index] = 1.0
        if len(self.k1_value):
            D[rows + 7, offset + self.n_focal + self.k1_index] = 1.0

    def save(self) -> tuple[F64, F64]:
        return self.value.copy(), self.k1_value.copy()

    def restore(self, saved: tuple[F64, F64]) -> None:
        self.value, self.k1_value = saved


class _PerPhoto:
    """Each photograph its own pose."""

    def __init__(self, R: F64, t: F64, lens: _Lens) -> None:
        self.R, self.t, self.lens = R.copy(), t.copy(), lens
        self.C = len(R)
        self.lens_offset = 6 * self.C

    @property
    def n(self) -> int:
        return 6 * self.C + self.lens.n

    def cameras(self) -> tuple[F64, F64, F64, F64]:
        return self.R, self.t, self.lens.focal(), self.lens.k1()

    def D(self) -> F64:
        D = np.zeros((PER_PHOTO * self.C, self.n))
        for c in range(self.C):
            D[PER_PHOTO * c : PER_PHOTO * c + 6, 6 * c : 6 * c + 6] = np.eye(6)
        self.lens.fill(D, 6 * self.C)
        return D

    def apply(self, step: F64) -> None:
        s = step[: 6 * self.C].reshape(self.C, 6)
        self.R = rodrigues(s[:, :3]) @ self.R
        self.t = self.t + s[:, 3:]
        self.lens.apply(step[6 * self.C :])


class _Rig:
    """Photograph (e, v): ``R = R_v R_e``, ``t = R_v t_e + t_v``; view 0 is the reference."""

    def __init__(self, R: F64, t: F64, expr: I64, view: I64, lens: _Lens) -> None:
        self.expr, self.view, self.lens = expr, view, lens
        self.E, self.V = int(expr.max()) + 1, int(view.max()) + 1
        self.Re = np.zeros((self.E, 3, 3))
        self.te = np.zeros((self.E, 3))
        ref = view == 0
        if not np.array_equal(np.sort(expr[ref]), np.arange(self.E)):
            raise InputError("rig: every expression needs a photograph from the reference camera")
        self.Re[expr[ref]], self.te[expr[ref]] = R[ref], t[ref]
        self.Rv = np.tile(np.eye(3), (self.V, 1, 1))
        self.tv = np.zeros((self.V, 3))
        for v in range(1, self.V):
            sel = np.nonzero(view == v)[0]
            rel = [R[c] @ self.Re[expr[c]].T for c in sel]
            U, _, Vt = np.linalg.svd(np.sum(rel, axis=0))
            self.Rv[v] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
            self.tv[v] = np.mean([t[c] - self.Rv[v] @ self.te[expr[c]] for c in sel], axis=0)
        self.C = len(expr)
        self.lens_offset = 6 * (self.V - 1) + 6 * self.E

    @property
    def n(self) -> int:
        return self.lens_offset + self.lens.n

    def cameras(self) -> tuple[F64, F64, F64, F64]:
        Rv, Re = self.Rv[self.view], self.Re[self.expr]
        R = Rv @ Re
        t = np.einsum("cij,cj->ci", Rv, self.te[self.expr]) + self.tv[self.view]
        return R, t, self.lens.focal(), self.lens.k1()

    def D(self) -> F64:
        D = np.zeros((PER_PHOTO * self.C, self.n))
        head = 6 * (self.V - 1)
        for c in range(self.C):
            v, e = int(self.view[c]), int(self.expr[c])
            rows = slice(PER_PHOTO * c, PER_PHOTO * c + 3), slice(PER_PHOTO * c + 3, PER_PHOTO * c + 6)
            he = head + 6 * e
            # delta omega_c = delta omega_v + R_v delta omega_e
            # delta t_c = -[R_v t_e]x delta omega_v + R_v delta t_e + delta t_v
            D[rows[0], he : he + 3] = self.Rv[v]
            D[rows[1], he + 3 : he + 6] = self.Rv[v]
            if v > 0:
                hv = 6 * (v - 1)
                D[rows[0], hv : hv + 3] = np.eye(3)
                D[rows[1], hv : hv + 3] = -skew(self.Rv[v] @ self.te[e])
                D[rows[1], hv + 3 : hv + 6] = np.eye(3)
        self.lens.fill(D, self.lens_offset)
        return D

    def apply(self, step: F64) -> None:
        sv = step[: 6 * (self.V - 1)].reshape(-1, 6)
        se = step[6 * (self.V - 1) : 6 * (self.V - 1) + 6 * self.E].reshape(-1, 6)
        self.Rv[1:] = rodrigues(sv[:, :3]) @ self.Rv[1:]
        self.tv[1:] = self.tv[1:] + sv[:, 3:]
        self.Re = rodrigues(se[:, :3]) @ self.Re
        self.te = self.te + se[:, 3:]
        self.lens.apply(step[self.lens_offset :])


# --------------------------------------------------------------------------------------------
# The reduced Levenberg-Marquardt iteration.


@dataclass
class _Obs:
    """Stacked observations of all expressions: photograph, point, pixel (centred), sigma."""

    cam: I64
    pt: I64
    xy: F64
    sigma: F64


def _project(R: F64, t: F64, f: F64, k1: F64, X: F64, obs: _Obs) -> tuple[F64, F64]:
    """(M, 3) points in the cameras' frames and (M, 2) their pixels relative to the principal
    point: ``f n (1 + k1 |n|^2)`` for ``n = (x/z, y/z)`` (OpenCV's k1)."""
    q = np.einsum("mij,mj->mi", R[obs.cam], X[obs.pt]) + t[obs.cam]
    z = np.maximum(q[:, 2], 1e-9)
    n = q[:, :2] / z[:, None]
    r2 = np.sum(n * n, axis=1)
    uv = f[obs.cam, None] * n * (1.0 + k1[obs.cam] * r2)[:, None]
    return q, uv


def _cost(r: F64, k: float) -> float:
    a = np.linalg.norm(r, axis=1)
    return float(np.sum(np.where(a <= k, a * a, 2.0 * k * a - k * k)))


@dataclass
class _Normal:
    """The Gauss-Newton normal equations at a state: camera part ``U`` (n_theta^2) and gradient
    ``g``, point blocks ``V`` (P, 3, 3) and gradients ``gp`` (P, 3), coupling ``B`` (8C x 3P,
    sparse, per photograph) and the photographs' map ``D`` (8C x n_theta)."""

    U: F64
    g: F64
    V: F64
    gp: F64
    B: scipy.sparse.csr_matrix
    D: F64

    def reduced(self, lam: float) -> tuple[F64, F64, F64]:
        """The Schur complement of the (damped) point blocks: (S, rhs, V^-1) with
        ``S dtheta = -rhs``."""
        P = len(self.V)
        Vd = self.V + lam * np.einsum("pii->pi", self.V)[:, :, None] * np.eye(3) + 1e-12 * np.eye(3)
        Vinv = np.linalg.inv(Vd)
        idx = 3 * np.arange(P)[:, None, None] + np.arange(3)
        Vi = scipy.sparse.csr_matrix(
            (
                Vinv.ravel(),
                (
                    np.broadcast_to(idx.transpose(0, 2, 1), Vinv.shape).ravel(),
                    np.broadcast_to(idx, Vinv.shape).ravel(),
                ),
            ),
            shape=(3 * P, 3 * P),
        )
        BV = self.B @ Vi
        S = self.U - self.D.T @ (BV @ self.B.T).toarray() @ self.D
        S[np.diag_indices_from(S)] += lam * np.diag(self.U) + 1e-12 * max(float(np.max(np.diag(self.U))), 1.0)
        rhs = self.g - self.D.T @ (BV @ self.gp.ravel())
        return S, rhs, Vinv


def _normal(model: _PerPhoto | _Rig, X: F64, obs: _Obs, r: F64, huber: float) -> _Normal:
    """The normal equations at ``model``'s state and points ``X``, with residuals ``r``
    (whitened) and Huber weights from them."""
    C, P, M = model.C, len(X), len(obs.cam)
    R, t, f, k1 = model.cameras()
    q, uv = _project(R, t, f, k1, X, obs)
    z = np.maximum(q[:, 2], 1e-9)
    n = q[:, :2] / z[:, None]
    r2 = np.sum(n * n, axis=1)
    fc, kc = f[obs.cam], k1[obs.cam]
    # d n / d q, (M, 2, 3), then d(u, v)/d n = f ((1 + k1 r^2) I + 2 k1 n n^T), whitened.
    dn = np.zeros((M, 2, 3))
    dn[:, 0, 0] = dn[:, 1, 1] = 1.0 / z
    dn[:, :, 2] = -n / z[:, None]
    duv = (1.0 + kc * r2)[:, None, None] * np.eye(2) + 2.0 * kc[:, None, None] * n[:, :, None] * n[:, None, :]
    duv *= (fc / obs.sigma)[:, None, None]
    dq = duv @ dn
    Jc = np.empty((M, 2, PER_PHOTO))
    Jc[:, :, :3] = dq @ -skew(q - t[obs.cam])  # left rotation increment
    Jc[:, :, 3:6] = dq
    Jc[:, :, 6] = uv / obs.sigma[:, None]  # d/d log f
    Jc[:, :, 7] = (fc * r2 / obs.sigma)[:, None] * n  # d/d k1
    Jp = dq @ R[obs.cam]
    a = np.linalg.norm(r, axis=1)
    w = np.where(a <= huber, 1.0, huber / np.maximum(a, 1e-12))
    Jcw, Jpw = Jc * w[:, None, None], Jp * w[:, None, None]
    A = np.zeros((C, PER_PHOTO, PER_PHOTO))
    np.add.at(A, obs.cam, np.einsum("mki,mkj->mij", Jcw, Jc))
    gc = np.zeros((C, PER_PHOTO))
    np.add.at(gc, obs.cam, np.einsum("mki,mk->mi", Jcw, r))
    V = np.zeros((P, 3, 3))
    np.add.at(V, obs.pt, np.einsum("mki,mkj->mij", Jpw, Jp))
    gp = np.zeros((P, 3))
    np.add.at(gp, obs.pt, np.einsum("mki,mk->mi", Jpw, r))
    Bo = np.einsum("mki,mkj->mij", Jcw, Jp)  # (M, PER_PHOTO, 3)
    rows = (PER_PHOTO * obs.cam[:, None, None] + np.arange(PER_PHOTO)[None, :, None]).repeat(3, axis=2)
    cols = (3 * obs.pt[:, None, None] + np.arange(3)[None, None, :]).repeat(PER_PHOTO, axis=1)
    B = scipy.sparse.csr_matrix((Bo.ravel(), (rows.ravel(), cols.ravel())), shape=(PER_PHOTO * C, 3 * P))
    D = model.D()
    U = D.T @ scipy.linalg.block_diag(*A) @ D
    return _Normal(U=U, g=D.T @ gc.ravel(), V=V, gp=gp, B=B, D=D)


def _whitened(model: _PerPhoto | _Rig, X: F64, obs: _Obs) -> tuple[F64, bool]:
    """(M, 2) residuals in standard deviations, and whether every point is in front."""
    q, uv = _project(*model.cameras(), X, obs)
    return (uv - obs.xy) / obs.sigma[:, None], bool(np.all(q[:, 2] > 0))


def _lm(model: _PerPhoto | _Rig, X: F64, obs: _Obs, huber: float, iterations: int) -> tuple[F64, int]:
    """Minimise the Huber cost of the whitened residuals over ``model``'s unknowns and the
    points ``X`` (P, 3); updates ``model`` in place and returns the points and steps taken."""
    lam = 1e-3
    r, _ = _whitened(model, X, obs)
    cost = _cost(r, huber)
    steps = 0
    for _ in range(iterations):
        normal = _normal(model, X, obs, r, huber)
        improved = converged = False
        while lam < 1e10:
            S, rhs, Vinv = normal.reduced(lam)
            try:
                dtheta = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(S), rhs)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            dphoto = normal.D @ dtheta
            dX = -np.einsum("pij,pj->pi", Vinv, normal.gp + (normal.B.T @ dphoto).reshape(-1, 3))
            saved = _save(model)
            model.apply(dtheta)
            r2, in_front = _whitened(model, X + dX, obs)
            cost2 = _cost(r2, huber) if in_front else np.inf
            if cost2 < cost:
                X, r = X + dX, r2
                converged = cost - cost2 < 1e-10 * cost
                cost = cost2
                lam = max(lam / 3.0, 1e-9)
                improved = True
                steps += 1
                break
            _restore(model, saved)
            lam *= 10.0
        if not improved or converged:
            break
    return X, steps


def _focal_std(model: _PerPhoto | _Rig, X: F64, obs: _Obs, huber: float) -> F64:
    """(groups,) first-order standard deviations of the free log focal lengths at the solution,
    in units of the observations' standard deviations: the relative uncertainty of each focal
    length (the similarity gauge leaves focal lengths alone, so the pseudo-inverse is safe)."""
    n = model.lens.n_focal
    if n == 0:
        return np.zeros(0)
    r, _ = _whitened(model, X, obs)
    S, _, _ = _normal(model, X, obs, r, huber).reduced(0.0)
    cov = np.linalg.pinv(S, rcond=1e-12, hermitian=True)
    at = model.lens_offset + np.arange(n)
    out: F64 = np.sqrt(np.maximum(np.diag(cov)[at], 0.0))
    return out


def _save(model: _PerPhoto | _Rig) -> tuple[tuple[F64, ...], tuple[F64, F64]]:
    if isinstance(model, _PerPhoto):
        return (model.R.copy(), model.t.copy()), model.lens.save()
    return (model.Rv.copy(), model.tv.copy(), model.Re.copy(), model.te.copy()), model.lens.save()


def _restore(model: _PerPhoto | _Rig, saved: tuple[tuple[F64, ...], tuple[F64, F64]]) -> None:
    poses, lens = saved
    if isinstance(model, _PerPhoto):
        model.R, model.t = poses
    else:
        model.Rv, model.tv, model.Re, model.te = poses
    model.lens.restore(lens)


def _triangulate(Ps: F64, obs_cam: I64, obs_pt: I64, xy: F64, P: int) -> F64:
    """(P, 3) linear (DLT) triangulation of every point from its observations (pixels)."""
    rows = np.concatenate(
        [xy[:, 0:1] * Ps[obs_cam, 2] - Ps[obs_cam, 0], xy[:, 1:2] * Ps[obs_cam, 2] - Ps[obs_cam, 1]]
    )
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    pts = np.concatenate([obs_pt, obs_pt])
    AtA = np.zeros((P, 4, 4))
    np.add.at(AtA, pts, rows[:, :, None] * rows[:, None, :])
    _, vecs = np.linalg.eigh(AtA)
    h = vecs[:, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        out: F64 = h[:, :3] / h[:, 3:4]
    return out


@dataclass(frozen=True, eq=False)
class _Stack:
    """Every expression's photographs (c), points (p: marks, then tracks) and observations."""

    cams: list[Camera]
    cam_expr: I64
    cam_name: tuple[str, ...]
    index: dict[tuple[str, str], int]
    obs: _Obs
    track_obs: NDArray[np.bool_]
    X: F64
    mark_vertex: dict[str, I64]
    points: dict[str, tuple[int, int, int]]  # expression -> first mark, first track, end


def _stack(use: Mapping[str, TrackedExpression], opts: TrackBundleOptions) -> _Stack:
    cams: list[Camera] = []
    cam_expr: list[int] = []
    cam_name: list[str] = []
    index: dict[tuple[str, str], int] = {}
    for e_i, (e, x) in enumerate(use.items()):
        for v, cam in x.cameras.cameras.items():
            index[(e, v)] = len(cams)
            cams.append(cam)
            cam_expr.append(e_i)
            cam_name.append(v)
    side = np.array([max(c.width, c.height) for c in cams], dtype=np.float64) / 1024.0
    centre = np.array([[c.cx, c.cy] for c in cams]).reshape(-1, 2)
    R = np.stack([c.R for c in cams])
    t = np.stack([c.t for c in cams])
    f = np.array([c.f for c in cams])
    Ps = np.stack([c.K @ np.hstack([c.R, c.t[:, None]]) for c in cams])
    parts: list[tuple[I64, I64, F64, F64, NDArray[np.bool_]]] = []
    X: list[F64] = []
    mark_vertex: dict[str, I64] = {}
    points: dict[str, tuple[int, int, int]] = {}
    n = 0
    for e, x in use.items():
        first = n
        # The marked points seen in two or more photographs (a point seen once has no depth).
        marks = [
            p
            for p in x.annotations.points_for("pose")
            if p.vertex in x.cameras.points and sum((e, v) in index for v in p.at) >= 2
        ]
        mark_vertex[e] = np.array([p.vertex for p in marks], dtype=np.int64)
        mc = [index[(e, v)] for p in marks for v in p.at if (e, v) in index]
        mp = [n + j for j, p in enumerate(marks) for v in p.at if (e, v) in index]
        mxy = [np.asarray(xy, dtype=np.float64) for p in marks for v, xy in p.at.items() if (e, v) in index]
        cam_m = np.array(mc, dtype=np.int64)
        xy_m = np.array(mxy, dtype=np.float64).reshape(-1, 2)
        parts.append(
            (
                cam_m,
                np.array(mp, dtype=np.int64),
                xy_m,
                opts.mark_sigma_px * side[cam_m],
                np.zeros(len(mc), bool),
            )
        )
        X += [np.asarray(x.cameras.points[p.vertex], dtype=np.float64) for p in marks]
        n += len(marks)
        first_track = n
        tr = x.tracks
        if tr.n_tracks:
            tc = np.array([index.get((e, tr.image_names[k]), -1) for k in tr.obs_image], dtype=np.int64)
            ok = tc >= 0
            Xt = _triangulate(Ps, tc[ok], tr.obs_track[ok], tr.obs_xy[ok], tr.n_tracks)
            # Tracks reprojecting badly with the starting cameras are left out from the start.
            sub = np.nonzero(ok)[0]
            q = np.einsum("mij,mj->mi", R[tc[sub]], Xt[tr.obs_track[sub]]) + t[tc[sub]]
            with np.errstate(divide="ignore", invalid="ignore"):
                proj = f[tc[sub], None] * q[:, :2] / q[:, 2:3] + centre[tc[sub]]
                err = np.linalg.norm(proj - tr.obs_xy[sub], axis=1) / side[tc[sub]]
            err = np.where((q[:, 2] > 0) & np.isfinite(err), err, np.inf)
            worst = np.zeros(tr.n_tracks)
            np.maximum.at(worst, tr.obs_track[sub], err)
            count = np.bincount(tr.obs_track[sub], minlength=tr.n_tracks)
            keep = (worst <= opts.start_px) & (count >= 2) & np.all(np.isfinite(Xt), axis=1)
            new = np.full(tr.n_tracks, -1, dtype=np.int64)
            new[keep] = np.arange(int(keep.sum()))
            o = ok & keep[tr.obs_track]
            parts.append(
                (
                    tc[o],
                    n + new[tr.obs_track[o]],
                    tr.obs_xy[o],
                    opts.track_sigma_px * side[tc[o]],
                    np.ones(int(o.sum()), bool),
                )
            )
            X += list(Xt[keep])
            n += int(keep.sum())
        points[e] = (first, first_track, n)
    obs_cam = np.concatenate([p[0] for p in parts])
    obs = _Obs(
        cam=obs_cam,
        pt=np.concatenate([p[1] for p in parts]),
        xy=np.concatenate([p[2] for p in parts]) - centre[obs_cam],
        sigma=np.concatenate([p[3] for p in parts]),
    )
    return _Stack(
        cams=cams,
        cam_expr=np.array(cam_expr, dtype=np.int64),
        cam_name=tuple(cam_name),
        index=index,
        obs=obs,
        track_obs=np.concatenate([p[4] for p in parts]),
        X=np.array(X, dtype=np.float64).reshape(-1, 3),
        mark_vertex=mark_vertex,
        points=points,
    )


def _model(st: _Stack, opts: TrackBundleOptions) -> _PerPhoto | _Rig:
    R = np.stack([c.R for c in st.cams])
    t = np.stack([c.t for c in st.cams])
    f = np.array([c.f for c in st.cams])
    groups = {"shared": ["all"] * len(st.cams), "per-camera": list(st.cam_name), "fixed": None}[opts.focal]
    # Each lens its own distortion: one coefficient per camera name.
    lens = _Lens(f, groups, list(st.cam_name) if opts.k1 else None)
    if opts.rig:
        views = list(dict.fromkeys(st.cam_name))
        return _Rig(R, t, st.cam_expr, np.array([views.index(v) for v in st.cam_name]), lens)
    return _PerPhoto(R, t, lens)


def _drop_outliers(model: _PerPhoto | _Rig, X: F64, obs: _Obs, sigmas: float) -> NDArray[np.bool_]:
    """Observations to keep: those within ``sigmas`` standard deviations, of points still seen
    twice."""
    _, uv = _project(*model.cameras(), X, obs)
    keep = np.linalg.norm((uv - obs.xy) / obs.sigma[:, None], axis=1) <= sigmas
    counts = np.bincount(obs.pt[keep], minlength=len(X))
    out: NDArray[np.bool_] = keep & (counts[obs.pt] >= 2)
    return out


@dataclass(frozen=True, eq=False)
class _Solved:
    model: _PerPhoto | _Rig
    X: F64
    obs: _Obs
    track_obs: NDArray[np.bool_]
    before: tuple[list[float], list[float]]
    steps: int
    dropped: int


def _solve(st: _Stack, opts: TrackBundleOptions) -> _Solved:
    """The adjustment from the stacked start: a first solution, its outliers dropped, again."""
    model = _model(st, opts)
    obs, track_obs = st.obs, st.track_obs
    before = _rms_by(model, st.X, obs, track_obs, st.cam_expr, len(st.points))
    X, steps = _lm(model, st.X, obs, opts.huber, opts.max_iterations)
    keep = _drop_outliers(model, X, obs, opts.outlier_sigmas)
    dropped = int((~keep).sum())
    if dropped:
        obs = _Obs(obs.cam[keep], obs.pt[keep], obs.xy[keep], obs.sigma[keep])
        track_obs = track_obs[keep]
        X, more = _lm(model, X, obs, opts.huber, opts.max_iterations)
        steps += more
    return _Solved(model, X, obs, track_obs, before, steps, dropped)


def refine_with_tracks(
    expressions: Mapping[str, TrackedExpression], options: TrackBundleOptions | None = None
) -> TrackBundleResult:
    """Adjust every expression's cameras to its feature tracks and marks (the module's method).

    Args:
        expressions: expression -> its starting cameras, marks and tracks. With
            ``options.rig`` the camera names are the rig's cameras; the first name of the first
            expression is the reference, and every expression must have a photograph from it.
        options: the camera model and the weights.

    Returns:
        The adjusted cameras of every expression, each in its template frame again. An
        expression with fewer than :data:`MIN_PHOTOS` photographs or :data:`MIN_TRACKS` tracks
        keeps its cameras (a note says so) unless a rig ties it to the others; all keep theirs
        when the tracks do not determine a focal length (:data:`MAX_FOCAL_STD`).

    Raises:
        InputError: no expressions, a rig without its reference camera in some expression.
        DegenerateDataError: an expression's marked points are too few or collinear to carry the
            solution back into the template's frame.
    """
    opts = TrackBundleOptions() if options is None else options
    if not expressions:
        raise InputError("expressions: nothing to adjust")
    notes: list[str] = []
    use: dict[str, TrackedExpression] = {}
    for e, x in expressions.items():
        if not opts.rig and len(x.cameras.cameras) < MIN_PHOTOS:
            notes.append(
                f"{e}: {len(x.cameras.cameras)} photograph(s) leave the angle between them to the "
                "depth of the face: cameras kept"
            )
        elif not opts.rig and x.tracks.n_tracks < MIN_TRACKS:
            notes.append(f"{e}: {x.tracks.n_tracks} feature tracks, too few: cameras kept")
        else:
            use[e] = x
    out: dict[str, CameraSet] = {e: x.cameras for e, x in expressions.items()}
    if use and not any(x.tracks.n_tracks for x in use.values()):
        notes.append("no feature tracks in any expression: cameras kept")
        use = {}
    if not use:
        return TrackBundleResult(out, {}, {}, {}, {}, 0, 0, notes)
    st = _stack(use, opts)
    solved = _solve(st, opts)
    focal_std: dict[str, float] = {}
    if opts.focal != "fixed":
        std = _focal_std(solved.model, solved.X, solved.obs, opts.huber)
        focal_std = dict(zip(solved.model.lens.names, map(float, std), strict=True))
        if std.size and float(np.max(std)) > MAX_FOCAL_STD:
            # Photographs whose optical axes meet near one point through a long lens, say: the
            # tracks fix the poses only given a focal length, which the landmarks' solution
            # guessed with the template's depth; adjusted to the tracks with that guess, the
            # poses would lose what the template's depth gave them.
            notes.append(
                f"the feature tracks do not determine the focal length (+-{np.max(std):.0%}): cameras kept"
            )
            return TrackBundleResult(out, {}, {}, {}, {}, solved.steps, 0, notes, focal_std)
    model, X, obs = solved.model, solved.X, solved.obs
    after = _rms_by(model, X, obs, solved.track_obs, st.cam_expr, len(use))
    before = solved.before
    steps, dropped = solved.steps, solved.dropped
    R, t, f, k1 = model.cameras()
    result = TrackBundleResult(out, {}, {}, {}, {}, steps, dropped, notes, focal_std)
    for e_i, (e, x) in enumerate(use.items()):
        first, first_track, end = st.points[e]
        if first_track - first < 3:
            raise DegenerateDataError(
                f"expression {e!r}: {first_track - first} marked points seen twice or more: too few to "
                "put the adjusted cameras back into the template's frame"
            )
        marks = X[first:first_track]
        start = st.X[first:first_track]
        sim = similarity_align(marks, start)
        cameras = {}
        for v, cam in x.cameras.cameras.items():
            c = st.index[(e, v)]
            cameras[v] = cam.replace(R=R[c], t=t[c], f=float(f[c])).transformed(sim.scale, sim.R, sim.t)
        out[e] = CameraSet(
            cameras=cameras,
            points={int(v): p for v, p in zip(st.mark_vertex[e], sim.apply(marks), strict=True)},
            rms_px=after[1][e_i],
            extra={**x.cameras.extra, "tracks": end - first_track},
        )
        live = (obs.pt >= first_track) & (obs.pt < end)
        result.tracks[e] = len(np.unique(obs.pt[live]))
        result.track_rms_px[e] = (before[0][e_i], after[0][e_i])
        result.mark_rms_px[e] = (before[1][e_i], after[1][e_i])
        result.focal_px[e] = {v: (float(x.cameras.cameras[v].f), float(cameras[v].f)) for v in cameras}
        if opts.k1:
            result.k1[e] = {v: float(k1[st.index[(e, v)]]) for v in cameras}
    return result


def _rms_by(
    model: _PerPhoto | _Rig, X: F64, obs: _Obs, track_obs: NDArray[np.bool_], cam_expr: I64, E: int
) -> tuple[list[float], list[float]]:
    """Per expression, RMS reprojection error (pixels) of the track and of the mark observations."""
    _, uv = _project(*model.cameras(), X, obs)
    err2 = np.sum((uv - obs.xy) ** 2, axis=1)
    e_of = cam_expr[obs.cam]
    out: tuple[list[float], list[float]] = ([], [])
    for e in range(E):
        for k, sel in enumerate((track_obs, ~track_obs)):
            s = sel & (e_of == e)
            out[k].append(float(np.sqrt(np.mean(err2[s]))) if s.any() else float("nan"))
    return out
