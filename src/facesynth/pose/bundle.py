"""Joint refinement beyond the paper: a bundle adjustment over all cameras and points.

Minimises the reprojection error of Eq. (1) over every camera (rotation, translation, and focal
length per camera, shared, or fixed) and every point at once, with
:func:`scipy.optimize.least_squares` (trust-region reflective, a Levenberg–Marquardt-type
method that handles a sparse Jacobian and robust losses), given the analytic Jacobian in its
sparse block structure, starting from the paper's solution (§2.1).

**Gauge.** Reprojections do not change under a similarity transform of the world (7 degrees of
freedom: translation, rotation, scale), so the problem has no unique minimum. The gauge is
removed explicitly with 7 extra residuals ``w G^T (p - p_0)``: ``G`` is an orthonormal basis of
the infinitesimal similarity motions of the starting points ``p_0`` (already aligned to the
template), so the solution cannot drift along them, while the shape itself is left entirely to
the photographs; with exact marks the minimum still reprojects exactly. A point seen in only one
view has a free depth along its ray; a weak prior ``d_i . (p_i - p_i^template) / prior_sigma`` on
such points alone, along the ray direction ``d_i``, settles it without pulling the point off its
ray (a depth ``prior_sigma`` off the template's costs as much as one pixel of reprojection
error).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.sparse
from scipy.optimize import least_squares

from facesynth.errors import InputError
from facesynth.pose.problem import FocalMode, PoseProblem
from facesynth.pose.state import PoseState
from facesynth.rotation import rodrigues, skew, so3_left_jacobian
from facesynth.typing import F64

__all__ = ["BundleInfo", "RobustLoss", "bundle_adjust", "focal_uncertainty", "undistort_k1"]

RobustLoss = Literal["linear", "huber", "soft_l1", "cauchy", "arctan"]

# Default standard deviation (world units: template cm) of the prior holding single-view points
# near the template. Face shapes differ from the template by about a centimetre.
DEFAULT_PRIOR_SIGMA = 2.0

# Above this many unknowns the trust-region subproblem is solved iteratively (LSMR on the
# sparse Jacobian) rather than by a dense SVD.
DENSE_LIMIT = 150


@dataclass(frozen=True)
class BundleInfo:
    """How the bundle adjustment ended.

    Attributes:
        iterations: Jacobian evaluations (scipy's ``njev``).
        function_evals: residual evaluations (``nfev``).
        converged: scipy's ``status > 0``.
        message: scipy's message.
        cost: final value of the (robust) objective ``0.5 sum rho(r^2)``.
        k1: the radial distortion estimated with ``estimate_k1`` (0 otherwise).
    """

    iterations: int
    function_evals: int
    converged: bool
    message: str
    cost: float
    k1: float = 0.0


def _gauge_basis(points: F64) -> F64:
    """(3P, 7) orthonormal basis of the infinitesimal similarity motions of (P, 3) points.

    Columns before orthonormalisation: translations ``e_a``, rotations ``e_a x (p - c)`` and
    the scaling ``p - c`` about the centroid ``c``.
    """
    centred = points - points.mean(axis=0)
    P = len(points)
    eye = np.eye(3)
    cols = [np.tile(eye[a], P) for a in range(3)]
    cols += [np.cross(eye[a], centred).ravel() for a in range(3)]
    cols.append(centred.ravel())
    Q, _ = np.linalg.qr(np.stack(cols, axis=1))
    return Q


class _Model:
    """Residuals and their analytic sparse Jacobian around a starting state.

    Unknowns per camera: a rotation vector ``omega`` (``R = rodrigues(omega) R_0``), ``t_x``,
    ``t_y``, ``eta`` and, with per-camera focal lengths, ``s``; then one shared focal length
    (``"shared"`` only); then the points. Residuals: the pixel residuals of Eq. (1) (u, v per
    mark), the 7 gauge rows, one depth-prior row per single-view point.
    """

    def __init__(
        self,
        problem: PoseProblem,
        start: PoseState,
        mode: FocalMode,
        prior_sigma: float,
        prior_points: F64,
        shape_sigma: float | None = None,
        focal_prior: F64 | None = None,
        focal_prior_sigma: float = 0.1,
    ) -> None:
        K, P, M = problem.n_cameras, problem.n_points, problem.n_obs
        self.K, self.P, self.M, self.mode = K, P, M, mode
        self.per_cam = 7 if mode == "per-camera" else 6
        self.n_cam = K * self.per_cam + (1 if mode == "shared" else 0)
        self.n = self.n_cam + 3 * P
        self.c, self.i = problem.obs_cam, problem.obs_pt
        self.xy = problem.centred_xy()
        self.R0 = start.R.copy()
        self.focal0 = start.focal.copy()
        self.prior_sigma = prior_sigma
        self.prior = prior_points
        self.p0 = start.points.ravel().copy()
        # The gauge rows' weight only sets how stiffly they hold; any positive value leaves the
        # optimum of the pixel residuals unchanged. One pixel per world unit matches their scale.
        self.gauge_rows = _gauge_basis(start.points).T.copy()  # (7, 3P)
        self.single = np.nonzero(problem.views_per_point() < 2)[0]
        n_single = len(self.single)
        # Viewing direction of each single-view point in its one image (world frame, at start).
        self.rays = np.zeros((n_single, 3))
        if n_single:
            first = np.array([np.nonzero(self.i == j)[0][0] for j in self.single], dtype=np.int64)
            cams = start.cameras(problem)
            centres = np.array([cams[k].centre for k in self.c[first]])
            self.rays = start.points[self.single] - centres
            self.rays /= np.linalg.norm(self.rays, axis=1, keepdims=True)

        # Fixed sparsity pattern: each pixel row touches its camera's block (and the shared
        # focal length) and its point's 3 coordinates; gauge rows all point coordinates; each
        # prior row its point's 3 coordinates.
        cam_cols = np.arange(self.per_cam)[None, :] + (self.c * self.per_cam)[:, None]
        pt_cols = self.n_cam + 3 * self.i[:, None] + np.arange(3)[None, :]
        obs_cols = np.concatenate([cam_cols, pt_cols], axis=1)
        if mode == "shared":
            obs_cols = np.concatenate([obs_cols, np.full((M, 1), self.n_cam - 1)], axis=1)
        width = obs_cols.shape[1]
        rows = [np.repeat(np.arange(2 * M), width), np.repeat(2 * M + np.arange(7), 3 * P)]
        cols = [np.repeat(obs_cols, 2, axis=0).ravel(), np.tile(self.n_cam + np.arange(3 * P), 7)]
        rows.append(2 * M + 7 + np.repeat(np.arange(n_single), 3))
        cols.append((self.n_cam + 3 * self.single[:, None] + np.arange(3)).ravel())
        self.shape_sigma = shape_sigma
        n_shape = 3 * P if shape_sigma is not None else 0
        if n_shape:
            rows.append(2 * M + 7 + n_single + np.arange(n_shape))
            cols.append(self.n_cam + np.arange(n_shape))
        # Focal-length prior rows (EXIF): (log f - log f_prior) / sigma, per camera with a prior.
        self.focal_prior = focal_prior
        self.focal_prior_sigma = focal_prior_sigma
        self.prior_cams = np.zeros(0, dtype=np.int64)
        if focal_prior is not None and mode != "fixed":
            self.prior_cams = np.nonzero(np.isfinite(focal_prior))[0]
        n_fp = len(self.prior_cams)
        start_fp = 2 * M + 7 + n_single + n_shape
        if n_fp:
            k = self.prior_cams
            if mode == "per-camera":
                rows.append(start_fp + np.repeat(np.arange(n_fp), 2))
                cols.append(np.stack([k * self.per_cam + 5, k * self.per_cam + 6], axis=1).ravel())
            else:
                rows.append(start_fp + np.arange(n_fp))
                cols.append(np.full(n_fp, self.n_cam - 1))
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)
        self.n_res = start_fp + n_fp
        self.n_single = n_single
        self.start_fp = start_fp

    def x0(self, start: PoseState) -> F64:
        x = np.zeros(self.n)
        cams = x[: self.K * self.per_cam].reshape(self.K, self.per_cam)
        cams[:, 3], cams[:, 4], cams[:, 5] = start.tx, start.ty, start.eta
        if self.mode == "per-camera":
            cams[:, 6] = start.s
        elif self.mode == "shared":
            x[self.n_cam - 1] = float(np.exp(np.mean(np.log(self.focal0))))
        x[self.n_cam :] = start.points.ravel()
        return x

    def unpack(self, x: F64) -> tuple[F64, F64, F64, F64, F64, F64, F64, F64]:
        cams = x[: self.K * self.per_cam].reshape(self.K, self.per_cam)
        omega = cams[:, 0:3]
        R = rodrigues(omega) @ self.R0
        tx, ty, eta = cams[:, 3], cams[:, 4], cams[:, 5]
        if self.mode == "per-camera":
            s = cams[:, 6]
            focal = s / eta
        else:
            focal = np.full(self.K, x[self.n_cam - 1]) if self.mode == "shared" else self.focal0
            s = focal * eta
        pts = x[self.n_cam :].reshape(self.P, 3)
        return omega, R, tx, ty, eta, s, focal, pts

    def state(self, x: F64) -> PoseState:
        _, R, tx, ty, eta, s, _, pts = self.unpack(x)
        return PoseState(R=R, tx=tx.copy(), ty=ty.copy(), eta=eta.copy(), s=s.copy(), points=pts.copy())

    def _focal_prior_values(self, eta: F64, s: F64, focal: F64) -> F64:
        """Jacobian entries of the focal-prior rows, in the order of their sparsity pattern."""
        k = self.prior_cams
        if not len(k):
            return np.zeros(0)
        w = 1.0 / self.focal_prior_sigma
        if self.mode == "per-camera":  # log f = log s - log eta
            out: F64 = np.stack([-w / eta[k], w / s[k]], axis=1).ravel()
            return out
        return np.full(len(k), w / focal[k[0]])

    def residuals(self, x: F64) -> F64:
        c, i, M = self.c, self.i, self.M
        _, R, tx, ty, eta, s, focal, pts = self.unpack(x)
        q = np.einsum("mij,mj->mi", R[c], pts[i])
        q[:, 0] += tx[c]
        q[:, 1] += ty[c]
        den = 1.0 + eta[c] * q[:, 2]
        out = np.empty(self.n_res)
        out[0 : 2 * M : 2] = s[c] * q[:, 0] / den - self.xy[:, 0]
        out[1 : 2 * M : 2] = s[c] * q[:, 1] / den - self.xy[:, 1]
        out[2 * M : 2 * M + 7] = self.gauge_rows @ (pts.ravel() - self.p0)
        diff = pts[self.single] - self.prior[self.single]
        end = 2 * M + 7 + self.n_single
        out[2 * M + 7 : end] = np.einsum("ij,ij->i", self.rays, diff) / self.prior_sigma
        if self.shape_sigma is not None:
            out[end : self.start_fp] = (pts - self.prior).ravel() / self.shape_sigma
        if len(self.prior_cams):
            assert self.focal_prior is not None
            k = self.prior_cams
            out[self.start_fp :] = (np.log(focal[k]) - np.log(self.focal_prior[k])) / self.focal_prior_sigma
        return out

    def jacobian(self, x: F64) -> scipy.sparse.csr_matrix:
        c, i, M = self.c, self.i, self.M
        omega, R, tx, ty, eta, s, focal, pts = self.unpack(x)
        Rp = np.einsum("mij,mj->mi", R[c], pts[i])
        q = Rp.copy()
        q[:, 0] += tx[c]
        q[:, 1] += ty[c]
        ek, sk = eta[c], s[c]
        den = 1.0 + ek * q[:, 2]
        dq = np.zeros((M, 2, 3))  # d(u, v) / dq
        dq[:, 0, 0] = sk / den
        dq[:, 1, 1] = sk / den
        dq[:, 0, 2] = -sk * q[:, 0] * ek / den**2
        dq[:, 1, 2] = -sk * q[:, 1] * ek / den**2
        # d(R(omega) p)/d omega = -X(R p) J_l(omega) (left Jacobian of SO(3)).
        d_omega = dq @ (-skew(Rp) @ so3_left_jacobian(omega)[c])
        d_t = dq[:, :, 0:2]
        d_eta = np.stack([-sk * q[:, 0] * q[:, 2], -sk * q[:, 1] * q[:, 2]], axis=1) / den[:, None] ** 2
        d_s = np.stack([q[:, 0], q[:, 1]], axis=1) / den[:, None]
        blocks = [d_omega, d_t]
        if self.mode == "per-camera":
            blocks += [d_eta[:, :, None], d_s[:, :, None]]
        else:  # s = f eta
            blocks.append((d_eta + focal[c][:, None] * d_s)[:, :, None])
        blocks.append(dq @ R[c])
        if self.mode == "shared":
            blocks.append((ek[:, None] * d_s)[:, :, None])
        vals = np.concatenate(
            [
                np.concatenate(blocks, axis=2).ravel(),
                self.gauge_rows.ravel(),
                (self.rays / self.prior_sigma).ravel(),
                np.full(3 * self.P if self.shape_sigma is not None else 0, 1.0 / (self.shape_sigma or 1.0)),
                self._focal_prior_values(eta, s, focal),
            ]
        )
        return scipy.sparse.csr_matrix((vals, (self.rows, self.cols)), shape=(self.n_res, self.n))


class _K1Model:
    """:class:`_Model` plus one radial distortion coefficient shared by all cameras (cameras of
    one model): a predicted centred pixel ``p`` is seen at ``p (1 + k1 |p|^2 / f^2)`` (Brown's
    first radial term, OpenCV's ``k1``). Its Jacobian is taken by finite differences over the
    same sparsity pattern (plus the ``k1`` column for every pixel row)."""

    def __init__(self, model: _Model) -> None:
        self.m = model
        rows = np.concatenate([model.rows, np.arange(2 * model.M)])
        cols = np.concatenate([model.cols, np.full(2 * model.M, model.n)])
        self.sparsity = scipy.sparse.csr_matrix(
            (np.ones(len(rows)), (rows, cols)), shape=(model.n_res, model.n + 1)
        )

    def residuals(self, xe: F64) -> F64:
        m = self.m
        x, k1 = xe[:-1], float(xe[-1])
        out = m.residuals(x)
        focal = m.unpack(x)[6][m.c]
        pred = out[: 2 * m.M].reshape(m.M, 2) + m.xy
        r2 = np.sum(pred * pred, axis=1) / focal**2
        out[: 2 * m.M] = (pred * (1.0 + k1 * r2)[:, None] - m.xy).ravel()
        return out


def undistort_k1(xy_centred: F64, k1: float, focal: F64) -> F64:
    """Invert ``p_d = p (1 + k1 |p|^2 / f^2)`` for (M, 2) centred pixels (fixed-point iteration;
    converges for the moderate distortion of camera lenses, ``|k1| r^2 < 0.3``)."""
    p = np.array(xy_centred, dtype=np.float64)
    f2 = np.asarray(focal, dtype=np.float64) ** 2
    for _ in range(20):
        p = xy_centred / (1.0 + k1 * np.sum(p * p, axis=1) / f2)[:, None]
    return p


def bundle_adjust(
    problem: PoseProblem,
    start: PoseState,
    *,
    focal_mode: FocalMode = "per-camera",
    prior_sigma: float = DEFAULT_PRIOR_SIGMA,
    prior_points: F64 | None = None,
    shape_sigma: float | None = None,
    focal_prior_px: F64 | None = None,
    focal_prior_sigma: float = 0.1,
    loss: RobustLoss = "linear",
    loss_scale_px: float = 1.0,
    max_evaluations: int = 200,
    tolerance: float = 1e-8,
    estimate_k1: bool = False,
) -> tuple[PoseState, BundleInfo]:
    """Refine all cameras and points jointly from ``start``; returns the new state.

    Args:
        problem: the observations.
        start: initial state (e.g. the paper's solution); its focal lengths are used as the known
            ones with ``focal_mode="fixed"`` and their geometric mean starts ``"shared"``.
        focal_mode: ``"per-camera"`` (one unknown focal length per image), ``"shared"`` (one for
            all) or ``"fixed"`` (known).
        prior_sigma: standard deviation of the depth prior on single-view points, world units.
        prior_points: (P, 3) positions that prior pulls toward (default: the problem's template
            positions).
        shape_sigma: with a value, every point (not only single-view ones) is also pulled toward
            its prior position with this standard deviation (world units). Beyond the paper: with
            few, narrowly spaced views (a ±20° rig) and noisy detected landmarks, the depth of the
            structure trades off against the angles between the views (the bas-relief ambiguity,
            Szeliski & Kang 1997); a known face shape within about a centimetre settles it.
            ``None`` leaves the shape to the photographs alone.
        focal_prior_px: (K,) prior focal lengths (e.g. from EXIF), NaN where none; each adds
            ``(log f - log f_prior) / focal_prior_sigma`` (``0.1``: a 10 % standard deviation).
        loss: robust loss on the pixel residuals (scipy's names); ``"linear"`` is least squares.
        loss_scale_px: residual size in pixels beyond which a robust loss down-weights.
        max_evaluations: cap on residual evaluations.
        tolerance: scipy's ``ftol`` and ``xtol`` (relative change of cost and of unknowns).
        estimate_k1: also estimate one radial distortion coefficient for all cameras (beyond
            the paper; :class:`_K1Model`); it is returned in :attr:`BundleInfo.k1` and the state's
            cameras are then pinholes for the undistorted marks (:func:`undistort_k1`).
    """
    if not prior_sigma > 0:
        raise InputError(f"prior_sigma: expected a positive length, got {prior_sigma}")
    if not loss_scale_px > 0:
        raise InputError(f"loss_scale_px: expected a positive number of pixels, got {loss_scale_px}")
    if shape_sigma is not None and not shape_sigma > 0:
        raise InputError(f"shape_sigma: expected a positive length or None, got {shape_sigma}")
    prior = problem.initial_points if prior_points is None else np.asarray(prior_points, dtype=np.float64)
    fp = None if focal_prior_px is None else np.asarray(focal_prior_px, dtype=np.float64)
    if fp is not None and (fp.shape != (problem.n_cameras,) or np.any(fp[np.isfinite(fp)] <= 0)):
        raise InputError(f"focal_prior_px: expected {problem.n_cameras} positive focal lengths or NaN")
    if not focal_prior_sigma > 0:
        raise InputError(f"focal_prior_sigma: expected a positive number, got {focal_prior_sigma}")
    model = _Model(problem, start, focal_mode, prior_sigma, prior, shape_sigma, fp, focal_prior_sigma)
    dense = model.n <= DENSE_LIMIT

    def jac(x: F64) -> F64 | scipy.sparse.csr_matrix:
        J = model.jacobian(x)
        return J.toarray() if dense else J

    common: dict[str, Any] = {
        "method": "trf",
        "x_scale": "jac",
        "loss": loss,
        "f_scale": loss_scale_px,
        "ftol": tolerance,
        "xtol": tolerance,
        "gtol": 1e-12,
        "max_nfev": max_evaluations,
    }
    k1 = 0.0
    if estimate_k1:
        wrapped = _K1Model(model)
        result = least_squares(
            wrapped.residuals,
            np.concatenate([model.x0(start), [0.0]]),
            jac="2-point",
            jac_sparsity=wrapped.sparsity,
            tr_solver="lsmr",
            **common,
        )
        x, k1 = result.x[:-1], float(result.x[-1])
    else:
        result = least_squares(
            model.residuals, model.x0(start), jac=jac, tr_solver="exact" if dense else "lsmr", **common
        )
        x = result.x
    info = BundleInfo(
        iterations=int(result.njev or 0),
        function_evals=int(result.nfev),
        converged=bool(result.status > 0),
        message=str(result.message),
        cost=float(result.cost),
        k1=k1,
    )
    return model.state(x), info


def focal_uncertainty(
    problem: PoseProblem, state: PoseState, *, focal_mode: FocalMode, sigma_px: float = 1.0
) -> F64:
    """(K,) standard deviation of each focal length, in pixels, if marks err by ``sigma_px``.

    First-order propagation: the covariance of the unknowns is ``sigma^2 (J^T J)^-1`` with the
    Jacobian of :func:`bundle_adjust`'s residuals at ``state`` (a focal length does not change
    under the gauge, so the gauge rows do not affect its variance). ``inf`` where the focal
    length is not determined at all (e.g. two views whose optical axes meet, the classic
    degeneracy of self-calibration; Hartley & Zisserman 2003, §19.4); 0 for known focal lengths.
    """
    K = problem.n_cameras
    if focal_mode == "fixed":
        return np.zeros(K)
    model = _Model(problem, state, focal_mode, DEFAULT_PRIOR_SIGMA, problem.initial_points)
    J = model.jacobian(model.x0(state))
    JtJ = (J.T @ J).toarray()
    # Equilibrate, then factor; only the focal columns of the inverse are needed.
    scale = np.sqrt(np.diag(JtJ))
    scale[scale == 0] = 1.0
    normed = JtJ / np.outer(scale, scale)
    if focal_mode == "shared":
        wanted = np.array([model.n_cam - 1])
    else:
        wanted = np.array([[k * model.per_cam + 5, k * model.per_cam + 6] for k in range(K)]).ravel()
    rhs = np.zeros((model.n, len(wanted)))
    rhs[wanted, np.arange(len(wanted))] = 1.0
    try:
        factor = scipy.linalg.cho_factor(normed)
        cols = scipy.linalg.cho_solve(factor, rhs)
    except np.linalg.LinAlgError:
        return np.full(K, np.inf)
    if np.linalg.norm(cols, ord=np.inf) * np.linalg.norm(normed, ord=np.inf) > 1e13:
        return np.full(K, np.inf)  # numerically singular: some combination is not determined
    cov = cols[wanted] / np.outer(scale[wanted], scale[wanted]) * sigma_px**2
    if focal_mode == "shared":
        return np.full(K, float(np.sqrt(max(cov[0, 0], 0.0))))
    out = np.empty(K)
    for k in range(K):
        # f = s / eta: gradient (-s / eta^2, 1 / eta) over (eta, s).
        g = np.array([-state.s[k] / state.eta[k] ** 2, 1.0 / state.eta[k]])
        sub = cov[2 * k : 2 * k + 2, 2 * k : 2 * k + 2]
        out[k] = float(np.sqrt(max(g @ sub @ g, 0.0)))
    return out
