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
from typing import Literal

import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.optimize import least_squares

from facesynth.errors import InputError
from facesynth.pose.problem import FocalMode, PoseProblem
from facesynth.pose.state import PoseState
from facesynth.rotation import rodrigues, skew, so3_left_jacobian

__all__ = ["BundleInfo", "RobustLoss", "bundle_adjust"]

F64 = NDArray[np.float64]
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
    """

    iterations: int
    function_evals: int
    converged: bool
    message: str
    cost: float


class _Layout:
    """Where each unknown lives in the parameter vector."""

    def __init__(self, problem: PoseProblem, mode: FocalMode) -> None:
        self.K, self.P, self.mode = problem.n_cameras, problem.n_points, mode
        self.per_cam = 7 if mode == "per-camera" else 6  # omega(3), tx, ty, eta, [s]
        self.n_cam = self.K * self.per_cam + (1 if mode == "shared" else 0)
        self.n = self.n_cam + 3 * self.P

    def cam_col(self, k: NDArray[np.int64], j: int) -> NDArray[np.int64]:
        return k * self.per_cam + j  # type: ignore[no-any-return]

    def pt_col(self, i: NDArray[np.int64], j: int) -> NDArray[np.int64]:
        return self.n_cam + 3 * i + j  # type: ignore[no-any-return]


def _unpack(x: F64, lay: _Layout, R0: F64, focal0: F64) -> tuple[F64, F64, F64, F64, F64, F64, F64, F64]:
    cams = x[: lay.K * lay.per_cam].reshape(lay.K, lay.per_cam)
    omega = cams[:, 0:3]
    R = rodrigues(omega) @ R0
    tx, ty, eta = cams[:, 3], cams[:, 4], cams[:, 5]
    if lay.mode == "per-camera":
        s = cams[:, 6]
        focal = s / eta
    elif lay.mode == "shared":
        focal = np.full(lay.K, x[lay.n_cam - 1])
        s = focal * eta
    else:
        focal = focal0
        s = focal * eta
    pts = x[lay.n_cam :].reshape(lay.P, 3)
    return omega, R, tx, ty, eta, s, focal, pts


def _gauge_basis(points: F64) -> F64:
    """(3P, 7) orthonormal basis of the infinitesimal similarity motions of (P, 3) points.

    Columns before orthonormalisation: translations ``e_a``, rotations ``e_a x (p - c)`` and
    the scaling ``p - c`` about the centroid ``c``.
    """
    centred = points - points.mean(axis=0)
    P = len(points)
    cols = []
    for a in range(3):
        e = np.zeros(3)
        e[a] = 1.0
        cols.append(np.tile(e, P))
    for a in range(3):
        e = np.zeros(3)
        e[a] = 1.0
        cols.append(np.cross(e, centred).ravel())
    cols.append(centred.ravel())
    Q, _ = np.linalg.qr(np.stack(cols, axis=1))
    return Q  # type: ignore[no-any-return]


def bundle_adjust(
    problem: PoseProblem,
    start: PoseState,
    *,
    focal_mode: FocalMode = "per-camera",
    prior_sigma: float = DEFAULT_PRIOR_SIGMA,
    prior_points: F64 | None = None,
    loss: RobustLoss = "linear",
    loss_scale_px: float = 1.0,
    max_evaluations: int = 200,
    tolerance: float = 1e-8,
) -> tuple[PoseState, BundleInfo]:
    """Refine all cameras and points jointly from ``start``; returns the new state.

    Args:
        problem: the observations.
        start: initial state (e.g. the paper's solution); its focal lengths are used as the known
            ones with ``focal_mode="fixed"`` and their geometric mean starts ``"shared"``.
        focal_mode: ``"per-camera"`` (one unknown focal length per image), ``"shared"`` (one for
            all) or ``"fixed"`` (known).
        prior_sigma: standard deviation of the prior on single-view points, world units (> 0).
        prior_points: (P, 3) positions that prior pulls toward (default: the problem's template
            positions).
        loss: robust loss on the residuals (scipy's names); ``"linear"`` is least squares.
        loss_scale_px: residual size in pixels beyond which a robust loss down-weights.
        max_evaluations: cap on residual evaluations.
        tolerance: scipy's ``ftol`` and ``xtol`` (relative change of cost and of unknowns).
    """
    if not prior_sigma > 0:
        raise InputError(f"prior_sigma: expected a positive length, got {prior_sigma}")
    if not loss_scale_px > 0:
        raise InputError(f"loss_scale_px: expected a positive number of pixels, got {loss_scale_px}")
    lay = _Layout(problem, focal_mode)
    K, P, M = lay.K, lay.P, problem.n_obs
    c, i = problem.obs_cam, problem.obs_pt
    xy = problem.centred_xy()
    prior = problem.initial_points if prior_points is None else np.asarray(prior_points, dtype=np.float64)
    R0 = start.R.copy()
    focal0 = start.focal.copy()

    x0 = np.zeros(lay.n)
    cams = x0[: K * lay.per_cam].reshape(K, lay.per_cam)
    cams[:, 3], cams[:, 4], cams[:, 5] = start.tx, start.ty, start.eta
    if focal_mode == "per-camera":
        cams[:, 6] = start.s
    elif focal_mode == "shared":
        x0[lay.n_cam - 1] = float(np.exp(np.mean(np.log(focal0))))
    x0[lay.n_cam :] = start.points.ravel()

    gauge = _gauge_basis(start.points)  # (3P, 7)
    single = np.nonzero(problem.views_per_point() < 2)[0]
    n_single = len(single)

    # Fixed sparsity pattern: each pixel residual row touches its camera's block (and the shared
    # focal length) and its point's 3 coordinates; each prior row one point coordinate.
    cam_cols = np.arange(lay.per_cam)[None, :] + (c * lay.per_cam)[:, None]  # (M, per_cam)
    pt_cols = lay.n_cam + 3 * i[:, None] + np.arange(3)[None, :]  # (M, 3)
    obs_cols = np.concatenate([cam_cols, pt_cols], axis=1)
    if focal_mode == "shared":
        obs_cols = np.concatenate([obs_cols, np.full((M, 1), lay.n_cam - 1)], axis=1)
    width = obs_cols.shape[1]
    rows_obs = np.repeat(np.arange(2 * M), width)
    cols_obs = np.repeat(obs_cols, 2, axis=0).ravel()
    rows_gauge = np.repeat(2 * M + np.arange(7), 3 * P)
    cols_gauge = np.tile(lay.n_cam + np.arange(3 * P), 7)
    single_cols = (lay.n_cam + 3 * single[:, None] + np.arange(3)).ravel()
    rows_prior = 2 * M + 7 + np.repeat(np.arange(n_single), 3)
    # Viewing direction of each single-view point in its one image (world frame, at the start).
    single_obs = np.array([np.nonzero(i == j)[0][0] for j in single], dtype=np.int64)
    rays = np.zeros((0, 3))
    if n_single:
        centres = -np.einsum(
            "kji,kj->ki",
            start.R[c[single_obs]],
            np.stack([start.tx, start.ty, 1.0 / start.eta], axis=1)[c[single_obs]],
        )
        rays = start.points[single] - centres
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    rows = np.concatenate([rows_obs, rows_gauge, rows_prior])
    cols = np.concatenate([cols_obs, cols_gauge, single_cols])
    n_res = 2 * M + 7 + n_single
    p0 = start.points.ravel().copy()
    # The gauge rows' weight only sets how stiffly they hold; any positive value leaves the
    # optimum of the pixel residuals unchanged. One pixel per world unit matches their scale.
    gauge_rows = gauge.T.copy()
    dense = lay.n <= DENSE_LIMIT

    def residuals(x: F64) -> F64:
        _, R, tx, ty, eta, s, _, pts = _unpack(x, lay, R0, focal0)
        q = np.einsum("mij,mj->mi", R[c], pts[i])
        q[:, 0] += tx[c]
        q[:, 1] += ty[c]
        den = 1.0 + eta[c] * q[:, 2]
        out = np.empty(n_res)
        out[0 : 2 * M : 2] = s[c] * q[:, 0] / den - xy[:, 0]
        out[1 : 2 * M : 2] = s[c] * q[:, 1] / den - xy[:, 1]
        out[2 * M : 2 * M + 7] = gauge_rows @ (pts.ravel() - p0)
        out[2 * M + 7 :] = np.einsum("ij,ij->i", rays, pts[single] - prior[single]) / prior_sigma
        return out

    def jacobian(x: F64) -> F64 | scipy.sparse.csr_matrix:
        omega, R, tx, ty, eta, s, focal, pts = _unpack(x, lay, R0, focal0)
        Rp = np.einsum("mij,mj->mi", R[c], pts[i])
        q = Rp.copy()
        q[:, 0] += tx[c]
        q[:, 1] += ty[c]
        ek, sk = eta[c], s[c]
        den = 1.0 + ek * q[:, 2]
        # d(u, v)/dq: (M, 2, 3)
        dq = np.zeros((M, 2, 3))
        dq[:, 0, 0] = sk / den
        dq[:, 1, 1] = sk / den
        dq[:, 0, 2] = -sk * q[:, 0] * ek / den**2
        dq[:, 1, 2] = -sk * q[:, 1] * ek / den**2
        d_omega = dq @ (-skew(Rp) @ so3_left_jacobian(omega)[c])  # (M, 2, 3)
        d_t = dq[:, :, 0:2]  # dq/dtx = e_x, dq/dty = e_y
        d_eta = np.stack([-sk * q[:, 0] * q[:, 2], -sk * q[:, 1] * q[:, 2]], axis=1) / den[:, None] ** 2
        d_s = np.stack([q[:, 0], q[:, 1]], axis=1) / den[:, None]  # (M, 2)
        d_pts = dq @ R[c]  # (M, 2, 3)
        blocks = [d_omega, d_t]
        if focal_mode == "per-camera":
            blocks += [d_eta[:, :, None], d_s[:, :, None]]
        else:
            fk = focal[c]
            blocks.append((d_eta + fk[:, None] * d_s)[:, :, None])
        blocks.append(d_pts)
        if focal_mode == "shared":
            blocks.append((ek[:, None] * d_s)[:, :, None])
        vals_obs = np.concatenate(blocks, axis=2)  # (M, 2, width)
        vals = np.concatenate(
            [vals_obs.ravel(), gauge_rows.ravel(), (rays / prior_sigma).ravel()]
        )
        J = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n_res, lay.n))
        return J.toarray() if dense else J

    result = least_squares(
        residuals,
        x0,
        jac=jacobian,  # type: ignore[arg-type]
        method="trf",
        x_scale="jac",
        loss=loss,
        f_scale=loss_scale_px,
        ftol=tolerance,
        xtol=tolerance,
        gtol=1e-12,
        max_nfev=max_evaluations,
        tr_solver="exact" if dense else "lsmr",
    )
    _, R, tx, ty, eta, s, _, pts = _unpack(result.x, lay, R0, focal0)
    state = PoseState(R=R, tx=tx.copy(), ty=ty.copy(), eta=eta.copy(), s=s.copy(), points=pts.copy())
    info = BundleInfo(
        iterations=int(result.njev or 0),
        function_evals=int(result.nfev),
        converged=bool(result.status > 0),
        message=str(result.message),
        cost=float(result.cost),
    )
    return state, info
