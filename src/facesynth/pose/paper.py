"""The paper's pose recovery: five alternating linear least-squares stages (§2.1, Appendix A).

Each stage solves one group of unknowns from Eq. (2), with the others held fixed, through the
normal equations (Eq. 7) built from the coefficients ``a_j, b_j`` of Appendix A:

1. ``s_k`` per camera (or one shared focal length, or nothing when focal lengths are known);
2. ``p_i`` per point (a 3x3 system per point);
3. ``R_k`` per camera, as an incremental rotation ``v`` linearised as ``I + X(v)`` (Eq. 10),
   applied with Rodrigues' formula (Eq. 8);
4. ``t_x, t_y`` per camera;
5. ``eta_k`` per camera.

The weights ``w_i^k = (1 + eta_k r_z^k . p_i)^-1`` are recomputed before every stage. Every
camera's (and every point's) system is independent, and all of them are built and solved at
once with vectorised numpy.

This module is the readable reference of the method. :func:`facesynth.pose.recover_pose` runs
the same sweep compiled (:mod:`facesynth.pose._kernel`, checked against this one in the tests),
because dozens of small numpy calls make one sweep cost ~0.3 ms and the alternation needs tens
to hundreds of sweeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.pose import _kernel
from facesynth.pose.problem import FocalMode, PoseProblem
from facesynth.pose.state import PoseState
from facesynth.rotation import rodrigues
from facesynth.typing import F64

__all__ = ["PaperSolveInfo", "solve_paper"]

# Relative Levenberg damping of each point's 3x3 system toward its current value: a point seen
# in a single view has a rank-2 system (its depth along the ray is free) and stays at the point
# of its ray closest to where it was. Damping toward the current value moves no fixed point.
POINT_DAMPING = 1e-6


@dataclass(frozen=True)
class PaperSolveInfo:
    """How the alternation ended.

    Attributes:
        iterations: full five-stage sweeps performed.
        converged: whether the RMS change fell below the tolerance before ``max_iterations``.
        rms_history: (iterations + 1,) RMS reprojection error in pixels, initial value first.
        stopped_because: ``"converged"``, ``"max_iterations"``, ``"non_finite"`` or
            ``"singular"``.
    """

    iterations: int
    converged: bool
    rms_history: F64
    stopped_because: str


class _Groups:
    """Per-camera and per-point summation of per-observation terms via one bincount each."""

    def __init__(self, problem: PoseProblem) -> None:
        self.K, self.P = problem.n_cameras, problem.n_points
        self.cam, self.pt = problem.obs_cam, problem.obs_pt
        nine = np.arange(9)
        self.cam9 = (self.cam[:, None] * 9 + nine).ravel()
        self.pt9 = (self.pt[:, None] * 9 + nine).ravel()
        three = np.arange(3)
        self.cam3 = (self.cam[:, None] * 3 + three).ravel()
        self.pt3 = (self.pt[:, None] * 3 + three).ravel()

    def scalar(self, ax: F64, bx: F64, ay: F64, by: F64) -> F64:
        """Per-camera solution of the scalar normal equation ``sum a^2 x = sum a b``."""
        num = np.bincount(self.cam, ax * bx + ay * by, minlength=self.K)
        den = np.bincount(self.cam, ax * ax + ay * ay, minlength=self.K)
        return num / den

    def normal3(self, ax: F64, bx: F64, ay: F64, by: F64, by_point: bool) -> tuple[F64, F64]:
        """Per-group 3x3 normal matrices ``sum a a^T`` and right-hand sides ``sum b a``."""
        n, idx9, idx3 = (self.P, self.pt9, self.pt3) if by_point else (self.K, self.cam9, self.cam3)
        outer = ax[:, :, None] * ax[:, None, :] + ay[:, :, None] * ay[:, None, :]
        rhs = bx[:, None] * ax + by[:, None] * ay
        N: F64 = np.bincount(idx9, outer.ravel(), minlength=n * 9).reshape(n, 3, 3).astype(np.float64)
        r: F64 = np.bincount(idx3, rhs.ravel(), minlength=n * 3).reshape(n, 3).astype(np.float64)
        return N, r


def _weights(state: PoseState, c: NDArray[np.int64], q: F64) -> F64:
    """``w = 1 / (1 + eta r_z . p)`` with ``q = R p`` (Eq. 2)."""
    return 1.0 / (1.0 + state.eta[c] * q[:, 2])


def _rotated(state: PoseState, problem: PoseProblem) -> F64:
    q: F64 = np.einsum("mij,mj->mi", state.R[problem.obs_cam], state.points[problem.obs_pt])
    return q


def _stage_scale(
    state: PoseState, problem: PoseProblem, g: _Groups, xy: F64, mode: FocalMode, focal: F64
) -> None:
    """Stage 1: ``s_k`` (Appendix A's scalar equations), or one shared focal length."""
    if mode == "fixed":
        return
    c = problem.obs_cam
    q = _rotated(state, problem)
    w = _weights(state, c, q)
    x, y = xy[:, 0], xy[:, 1]
    lhs_x = w * x * (1.0 + state.eta[c] * q[:, 2])  # = x exactly; kept in the paper's form
    lhs_y = w * y * (1.0 + state.eta[c] * q[:, 2])
    ax = w * (q[:, 0] + state.tx[c])
    ay = w * (q[:, 1] + state.ty[c])
    if mode == "per-camera":
        state.s = g.scalar(ax, lhs_x, ay, lhs_y)
    else:  # shared: s_k = f eta_k, one f for all cameras
        ax, ay = ax * state.eta[c], ay * state.eta[c]
        f = float(np.sum(ax * lhs_x + ay * lhs_y) / np.sum(ax * ax + ay * ay))
        focal[:] = f
        state.s = f * state.eta


def _stage_points(state: PoseState, problem: PoseProblem, g: _Groups, xy: F64) -> None:
    """Stage 2: every ``p_i`` from its 3x3 normal equations (Appendix A)."""
    c = problem.obs_cam
    q = _rotated(state, problem)
    w = _weights(state, c, q)
    x, y = xy[:, 0], xy[:, 1]
    R = state.R[c]
    eta, s = state.eta[c], state.s[c]
    ax = w[:, None] * (x[:, None] * eta[:, None] * R[:, 2] - s[:, None] * R[:, 0])
    ay = w[:, None] * (y[:, None] * eta[:, None] * R[:, 2] - s[:, None] * R[:, 1])
    bx = w * (s * state.tx[c] - x)
    by = w * (s * state.ty[c] - y)
    N, r = g.normal3(ax, bx, ay, by, by_point=True)
    lam = POINT_DAMPING * np.trace(N, axis1=1, axis2=2)[:, None] / 3.0
    N = N + lam[:, :, None] * np.eye(3)
    r = r + lam * state.points
    state.points = np.linalg.solve(N, r[:, :, None])[:, :, 0]


def _stage_rotation(state: PoseState, problem: PoseProblem, g: _Groups, xy: F64) -> None:
    """Stage 3: incremental rotations ``v_k`` from Eq. (10), applied as ``R <- R~(v) R``."""
    c = problem.obs_cam
    q = _rotated(state, problem)
    w = _weights(state, c, q)
    x, y = xy[:, 0], xy[:, 1]
    eta, s = state.eta[c], state.s[c]
    zero = np.zeros(len(q))
    # Coefficients of v in the rows of [I + X(v)] q: (v x q)_x, (v x q)_y, (v x q)_z.
    cx_ = np.stack([zero, q[:, 2], -q[:, 1]], axis=1)
    cy_ = np.stack([-q[:, 2], zero, q[:, 0]], axis=1)
    cz_ = np.stack([q[:, 1], -q[:, 0], zero], axis=1)
    ax = w[:, None] * ((x * eta)[:, None] * cz_ - s[:, None] * cx_)
    ay = w[:, None] * ((y * eta)[:, None] * cz_ - s[:, None] * cy_)
    bx = -w * (x + x * eta * q[:, 2] - s * (q[:, 0] + state.tx[c]))
    by = -w * (y + y * eta * q[:, 2] - s * (q[:, 1] + state.ty[c]))
    N, r = g.normal3(ax, bx, ay, by, by_point=False)
    v = np.linalg.solve(N, r[:, :, None])[:, :, 0]
    state.R = rodrigues(v) @ state.R


def _stage_translation(state: PoseState, problem: PoseProblem, g: _Groups, xy: F64) -> None:
    """Stage 4: ``t_x`` and ``t_y`` per camera (scalar equations)."""
    c = problem.obs_cam
    q = _rotated(state, problem)
    w = _weights(state, c, q)
    x, y = xy[:, 0], xy[:, 1]
    eta, s = state.eta[c], state.s[c]
    a = w * s
    zero = np.zeros(len(q))
    state.tx = g.scalar(a, w * (x + x * eta * q[:, 2] - s * q[:, 0]), zero, zero)
    state.ty = g.scalar(zero, zero, a, w * (y + y * eta * q[:, 2] - s * q[:, 1]))


def _stage_eta(
    state: PoseState, problem: PoseProblem, g: _Groups, xy: F64, mode: FocalMode, focal: F64
) -> None:
    """Stage 5: ``eta_k`` per camera; with known or shared focal length ``s = f eta`` is kept."""
    c = problem.obs_cam
    q = _rotated(state, problem)
    w = _weights(state, c, q)
    x, y = xy[:, 0], xy[:, 1]
    px, py = q[:, 0] + state.tx[c], q[:, 1] + state.ty[c]
    if mode == "per-camera":
        s = state.s[c]
        state.eta = g.scalar(w * x * q[:, 2], w * (s * px - x), w * y * q[:, 2], w * (s * py - y))
    else:
        f = focal[c]
        state.eta = g.scalar(w * (x * q[:, 2] - f * px), -w * x, w * (y * q[:, 2] - f * py), -w * y)
        state.s = focal * state.eta


def rms_px(state: PoseState, problem: PoseProblem, xy: F64) -> float:
    """RMS reprojection error in pixels over all observations (per coordinate pair)."""
    r = state.residuals(problem, xy)
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def solve_paper(
    problem: PoseProblem,
    state: PoseState,
    *,
    focal_mode: FocalMode = "per-camera",
    max_iterations: int = 3000,
    rtol: float = 1e-7,
    atol_px: float = 1e-10,
    acceleration: int = 10,
    compiled: bool = True,
) -> PaperSolveInfo:
    """Iterate the five stages of §2.1 on ``state`` (modified in place) until convergence.

    Convergence: the RMS reprojection error changes by less than ``rtol * rms + atol_px``
    between two sweeps, or ``max_iterations`` sweeps. With ``focal_mode="fixed"`` the focal
    lengths are ``state.s / state.eta`` at entry; ``"shared"`` starts from their geometric mean.

    Args:
        acceleration: Anderson history length of the compiled loop (see
            :func:`facesynth.pose._kernel.paper_loop`); 0 runs the paper's iteration unchanged.
        compiled: run the compiled sweep (default) or these numpy stages (``acceleration`` must
            then be 0).
    """
    if not compiled and acceleration:
        raise InputError("the numpy stages run unaccelerated: pass acceleration=0 with compiled=False")
    xy = problem.centred_xy()
    focal = state.focal.copy()
    if focal_mode == "shared":
        focal[:] = float(np.exp(np.mean(np.log(focal))))
        state.s = focal * state.eta
    if compiled:
        history = np.zeros(max_iterations + 1)
        iterations, status, _ = _kernel.paper_loop(
            state.R, state.tx, state.ty, state.eta, state.s, state.points, focal,
            problem.obs_cam, problem.obs_pt, np.ascontiguousarray(xy[:, 0]),
            np.ascontiguousarray(xy[:, 1]), _kernel.MODE_CODES[focal_mode], POINT_DAMPING,
            max_iterations, rtol, atol_px, acceleration, history,
        )  # fmt: skip
        stopped = _kernel.STATUS_NAMES[status]
        return PaperSolveInfo(
            iterations=int(iterations),
            converged=stopped == "converged",
            rms_history=history[: iterations + 1].copy(),
            stopped_because=stopped,
        )
    g = _Groups(problem)
    hist = [rms_px(state, problem, xy)]
    stopped = "max_iterations"
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 - reported afterwards
        try:
            _stage_scale(state, problem, g, xy, focal_mode, focal)
            _stage_points(state, problem, g, xy)
            _stage_rotation(state, problem, g, xy)
            _stage_translation(state, problem, g, xy)
            _stage_eta(state, problem, g, xy, focal_mode, focal)
        except np.linalg.LinAlgError:
            stopped = "singular"
            break
        if not state.is_finite():
            stopped = "non_finite"
            break
        hist.append(rms_px(state, problem, xy))
        if abs(hist[-2] - hist[-1]) <= rtol * hist[-1] + atol_px:
            stopped = "converged"
            break
    return PaperSolveInfo(
        iterations=iterations,
        converged=stopped == "converged",
        rms_history=np.asarray(hist),
        stopped_because=stopped,
    )
