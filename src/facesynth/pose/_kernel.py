"""Compiled (numba) form of the paper's five-stage sweep and its Anderson-accelerated loop.

The stages are those of :mod:`facesynth.pose.paper`, written as loops over observations so one
sweep costs microseconds instead of the ~0.3 ms that dozens of small numpy calls take; the test
suite checks a compiled sweep against the numpy stages to round-off.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.typing import F64

__all__ = ["MODE_CODES", "STATUS_NAMES", "paper_loop", "sweep"]

MODE_CODES = {"per-camera": 0, "shared": 1, "fixed": 2}
STATUS_NAMES = ("converged", "max_iterations", "non_finite", "singular")


@numba.njit(cache=True, inline="always")
def _rot(R: F64, k: int, p0: float, p1: float, p2: float) -> tuple[float, float, float]:
    return (
        R[k, 0, 0] * p0 + R[k, 0, 1] * p1 + R[k, 0, 2] * p2,
        R[k, 1, 0] * p0 + R[k, 1, 1] * p1 + R[k, 1, 2] * p2,
        R[k, 2, 0] * p0 + R[k, 2, 1] * p1 + R[k, 2, 2] * p2,
    )


@numba.njit(cache=True)
def _solve3(N: F64, r: F64, out: F64) -> bool:
    """Solve the 3x3 system ``N out = r`` by the adjugate; False when (numerically) singular."""
    c00 = N[1, 1] * N[2, 2] - N[1, 2] * N[2, 1]
    c01 = N[1, 2] * N[2, 0] - N[1, 0] * N[2, 2]
    c02 = N[1, 0] * N[2, 1] - N[1, 1] * N[2, 0]
    det = N[0, 0] * c00 + N[0, 1] * c01 + N[0, 2] * c02
    scale = abs(N[0, 0]) + abs(N[1, 1]) + abs(N[2, 2])
    if not (abs(det) > 1e-14 * scale**3) or not np.isfinite(det):
        return False
    c10 = N[0, 2] * N[2, 1] - N[0, 1] * N[2, 2]
    c11 = N[0, 0] * N[2, 2] - N[0, 2] * N[2, 0]
    c12 = N[0, 1] * N[2, 0] - N[0, 0] * N[2, 1]
    c20 = N[0, 1] * N[1, 2] - N[0, 2] * N[1, 1]
    c21 = N[0, 2] * N[1, 0] - N[0, 0] * N[1, 2]
    c22 = N[0, 0] * N[1, 1] - N[0, 1] * N[1, 0]
    out[0] = (c00 * r[0] + c10 * r[1] + c20 * r[2]) / det
    out[1] = (c01 * r[0] + c11 * r[1] + c21 * r[2]) / det
    out[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det
    return True


@numba.njit(cache=True)
def _rodrigues_left(R: F64, k: int, v0: float, v1: float, v2: float) -> None:
    """``R[k] <- R~(v) R[k]`` with Rodrigues' formula (Eq. 8)."""
    theta = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if theta < 1e-6:
        a = 1.0 - theta * theta / 6.0
        b = 0.5 - theta * theta / 24.0
    else:
        a = np.sin(theta) / theta
        b = (1.0 - np.cos(theta)) / (theta * theta)
    X = np.array([[0.0, -v2, v1], [v2, 0.0, -v0], [-v1, v0, 0.0]])
    Rt = np.eye(3) + a * X + b * (X @ X)
    R[k] = Rt @ R[k].copy()


@numba.njit(cache=True)
def sweep(
    R: F64,
    tx: F64,
    ty: F64,
    eta: F64,
    s: F64,
    pts: F64,
    focal: F64,
    cam: NDArray[np.int64],
    pt: NDArray[np.int64],
    x: F64,
    y: F64,
    mode: int,
    damping: float,
) -> bool:
    """One sweep of the five stages of §2.1, in place. False if a system was singular."""
    K = R.shape[0]
    P = pts.shape[0]
    M = cam.shape[0]
    num = np.zeros(K)
    den = np.zeros(K)
    # Stage 1: s_k. The paper's left-hand side w x (1 + eta r_z.p) is exactly x.
    if mode != 2:
        for m in range(M):
            k = cam[m]
            q0, q1, q2 = _rot(R, k, pts[pt[m], 0], pts[pt[m], 1], pts[pt[m], 2])
            w = 1.0 / (1.0 + eta[k] * q2)
            ax = w * (q0 + tx[k])
            ay = w * (q1 + ty[k])
            if mode == 1:
                ax *= eta[k]
                ay *= eta[k]
            num[k] += ax * x[m] + ay * y[m]
            den[k] += ax * ax + ay * ay
        if mode == 0:
            for k in range(K):
                s[k] = num[k] / den[k]
        else:
            f = num.sum() / den.sum()
            for k in range(K):
                focal[k] = f
                s[k] = f * eta[k]
    # Stage 2: p_i from 3x3 normal equations, damped toward the current value.
    N = np.zeros((P, 3, 3))
    r = np.zeros((P, 3))
    for m in range(M):
        k = cam[m]
        i = pt[m]
        q0, q1, q2 = _rot(R, k, pts[i, 0], pts[i, 1], pts[i, 2])
        w = 1.0 / (1.0 + eta[k] * q2)
        bx = w * (s[k] * tx[k] - x[m])
        by = w * (s[k] * ty[k] - y[m])
        for a in range(3):
            axa = w * (x[m] * eta[k] * R[k, 2, a] - s[k] * R[k, 0, a])
            aya = w * (y[m] * eta[k] * R[k, 2, a] - s[k] * R[k, 1, a])
            r[i, a] += bx * axa + by * aya
            for b in range(3):
                axb = w * (x[m] * eta[k] * R[k, 2, b] - s[k] * R[k, 0, b])
                ayb = w * (y[m] * eta[k] * R[k, 2, b] - s[k] * R[k, 1, b])
                N[i, a, b] += axa * axb + aya * ayb
    sol = np.zeros(3)
    for i in range(P):
        lam = damping * (N[i, 0, 0] + N[i, 1, 1] + N[i, 2, 2]) / 3.0
        for a in range(3):
            N[i, a, a] += lam
            r[i, a] += lam * pts[i, a]
        if not _solve3(N[i], r[i], sol):
            return False
        pts[i, 0], pts[i, 1], pts[i, 2] = sol[0], sol[1], sol[2]
    # Stage 3: incremental rotation v_k from Eq. (10).
    Nc = np.zeros((K, 3, 3))
    rc = np.zeros((K, 3))
    ax3 = np.zeros(3)
    ay3 = np.zeros(3)
    for m in range(M):
        k = cam[m]
        q0, q1, q2 = _rot(R, k, pts[pt[m], 0], pts[pt[m], 1], pts[pt[m], 2])
        w = 1.0 / (1.0 + eta[k] * q2)
        xe = x[m] * eta[k]
        ye = y[m] * eta[k]
        # rows of [I + X(v)] q as linear functions of v: (0, q2, -q1), (-q2, 0, q0), (q1, -q0, 0)
        ax3[0] = w * (xe * q1 - 0.0)
        ax3[1] = w * (xe * -q0 - s[k] * q2)
        ax3[2] = w * (0.0 + s[k] * q1)
        ay3[0] = w * (ye * q1 + s[k] * q2)
        ay3[1] = w * (ye * -q0)
        ay3[2] = w * (-s[k] * q0)
        bx = -w * (x[m] + xe * q2 - s[k] * (q0 + tx[k]))
        by = -w * (y[m] + ye * q2 - s[k] * (q1 + ty[k]))
        for a in range(3):
            rc[k, a] += bx * ax3[a] + by * ay3[a]
            for b in range(3):
                Nc[k, a, b] += ax3[a] * ax3[b] + ay3[a] * ay3[b]
    for k in range(K):
        if not _solve3(Nc[k], rc[k], sol):
            return False
        _rodrigues_left(R, k, sol[0], sol[1], sol[2])
    # Stage 4: t_x, t_y.
    numx = np.zeros(K)
    numy = np.zeros(K)
    den[:] = 0.0
    for m in range(M):
        k = cam[m]
        q0, q1, q2 = _rot(R, k, pts[pt[m], 0], pts[pt[m], 1], pts[pt[m], 2])
        w = 1.0 / (1.0 + eta[k] * q2)
        a = w * s[k]
        numx[k] += a * w * (x[m] + x[m] * eta[k] * q2 - s[k] * q0)
        numy[k] += a * w * (y[m] + y[m] * eta[k] * q2 - s[k] * q1)
        den[k] += a * a
    for k in range(K):
        tx[k] = numx[k] / den[k]
        ty[k] = numy[k] / den[k]
    # Stage 5: eta_k (with s = f eta kept when the focal length is known or shared).
    num[:] = 0.0
    den[:] = 0.0
    for m in range(M):
        k = cam[m]
        q0, q1, q2 = _rot(R, k, pts[pt[m], 0], pts[pt[m], 1], pts[pt[m], 2])
        w = 1.0 / (1.0 + eta[k] * q2)
        px = q0 + tx[k]
        py = q1 + ty[k]
        if mode == 0:
            ax = w * x[m] * q2
            ay = w * y[m] * q2
            bx = w * (s[k] * px - x[m])
            by = w * (s[k] * py - y[m])
        else:
            ax = w * (x[m] * q2 - focal[k] * px)
            ay = w * (y[m] * q2 - focal[k] * py)
            bx = -w * x[m]
            by = -w * y[m]
        num[k] += ax * bx + ay * by
        den[k] += ax * ax + ay * ay
    for k in range(K):
        eta[k] = num[k] / den[k]
        if mode != 0:
            s[k] = focal[k] * eta[k]
    return True


@numba.njit(cache=True)
def rms(
    R: F64,
    tx: F64,
    ty: F64,
    eta: F64,
    s: F64,
    pts: F64,
    cam: NDArray[np.int64],
    pt: NDArray[np.int64],
    x: F64,
    y: F64,
) -> float:
    """RMS reprojection error (pixels); inf if a point lies at or behind a camera."""
    acc = 0.0
    M = cam.shape[0]
    for m in range(M):
        k = cam[m]
        q0, q1, q2 = _rot(R, k, pts[pt[m], 0], pts[pt[m], 1], pts[pt[m], 2])
        d = 1.0 + eta[k] * q2
        if not d > 0.0:
            return np.inf
        ex = s[k] * (q0 + tx[k]) / d - x[m]
        ey = s[k] * (q1 + ty[k]) / d - y[m]
        acc += ex * ex + ey * ey
    return float(np.sqrt(acc / M))


@numba.njit(cache=True)
def _log_rel(R: F64, Rref: F64, k: int, out: F64, o: int) -> None:
    """Rotation vector of ``R[k] Rref[k]^T``.

    ``(A - A^T) / 2 = sin(theta) X(n)`` and ``(tr A - 1) / 2 = cos(theta)``; accurate for angles
    well below pi, which :func:`paper_loop` guarantees by re-anchoring ``Rref`` beyond 1.5 rad.
    """
    A = R[k] @ Rref[k].T
    c = (A[0, 0] + A[1, 1] + A[2, 2] - 1.0) / 2.0
    vx = (A[2, 1] - A[1, 2]) / 2.0
    vy = (A[0, 2] - A[2, 0]) / 2.0
    vz = (A[1, 0] - A[0, 1]) / 2.0
    sn = np.sqrt(vx * vx + vy * vy + vz * vz)
    if sn < 1e-12:
        out[o], out[o + 1], out[o + 2] = vx, vy, vz
        return
    angle = np.arctan2(sn, c)
    out[o], out[o + 1], out[o + 2] = vx / sn * angle, vy / sn * angle, vz / sn * angle


@numba.njit(cache=True)
def _pack(
    R: F64,
    Rref: F64,
    tx: F64,
    ty: F64,
    eta: F64,
    s: F64,
    focal: F64,
    pts: F64,
    sc: F64,
    mode: int,
    z: F64,
) -> None:
    K = R.shape[0]
    for k in range(K):
        _log_rel(R, Rref, k, z, 3 * k)
        z[3 * K + k] = tx[k]
        z[4 * K + k] = ty[k]
        z[5 * K + k] = eta[k] * sc[k]
        z[6 * K + k] = (s[k] if mode == 0 else focal[k]) * sc[K + k]
    z[7 * K :] = pts.ravel()


@numba.njit(cache=True)
def _unpack(
    z: F64,
    Rref: F64,
    sc: F64,
    mode: int,
    R: F64,
    tx: F64,
    ty: F64,
    eta: F64,
    s: F64,
    focal: F64,
    pts: F64,
) -> None:
    K = R.shape[0]
    for k in range(K):
        R[k] = Rref[k]
        _rodrigues_left(R, k, z[3 * k], z[3 * k + 1], z[3 * k + 2])
        tx[k] = z[3 * K + k]
        ty[k] = z[4 * K + k]
        eta[k] = z[5 * K + k] / sc[k]
        if mode == 0:
            s[k] = z[6 * K + k] / sc[K + k]
        else:
            focal[k] = z[6 * K + k] / sc[K + k]
            s[k] = focal[k] * eta[k]
    pts[:] = z[7 * K :].reshape(pts.shape)


@numba.njit(cache=True)
def paper_loop(
    R: F64,
    tx: F64,
    ty: F64,
    eta: F64,
    s: F64,
    pts: F64,
    focal: F64,
    cam: NDArray[np.int64],
    pt: NDArray[np.int64],
    x: F64,
    y: F64,
    mode: int,
    damping: float,
    max_iter: int,
    rtol: float,
    atol: float,
    history_size: int,
    history: F64,
) -> tuple[int, int, int]:
    """Iterate :func:`sweep` to convergence, in place, with safeguarded Anderson acceleration.

    The fixed-point map is one sweep ``G``. With ``history_size = m > 0``, each step mixes the
    last ``m`` sweeps (Anderson type II, Walker & Ni 2011): ``z <- G(z) - dG gamma`` with
    ``gamma = argmin |f - dF gamma|``, ``f = G(z) - z``; the mixed point is kept only when its
    reprojection error is no worse than the plain sweep's, so every accepted step is at least as
    good as the paper's own iteration. ``m = 0`` is the paper's iteration unchanged.

    Returns:
        (iterations, status, rejected): status indexes :data:`STATUS_NAMES`; ``history[0..it]``
        holds the RMS after each iteration.
    """
    K = R.shape[0]
    n = 7 * K + pts.size
    sc = np.empty(2 * K)
    for k in range(K):
        sc[k] = 1.0 / eta[k]
        sc[K + k] = 1.0 / (s[k] if mode == 0 else focal[k])
    Rref = R.copy()
    z = np.empty(n)
    gz = np.empty(n)
    _pack(R, Rref, tx, ty, eta, s, focal, pts, sc, mode, z)
    m_max = max(history_size, 1)
    dF = np.zeros((m_max, n))
    dG = np.zeros((m_max, n))
    f_prev = np.zeros(n)
    g_prev = np.zeros(n)
    have_prev = False
    count = 0
    head = 0
    rejected = 0
    # Working copies for the accelerated candidate.
    R2 = R.copy()
    tx2, ty2, eta2, s2, f2, pts2 = (
        tx.copy(),
        ty.copy(),
        eta.copy(),
        s.copy(),
        focal.copy(),
        pts.copy(),
    )
    history[0] = rms(R, tx, ty, eta, s, pts, cam, pt, x, y)
    status = 1
    it = 0
    for it in range(1, max_iter + 1):
        # Plain sweep from z (state arrays currently hold z).
        if not sweep(R, tx, ty, eta, s, pts, focal, cam, pt, x, y, mode, damping):
            status = 3
            break
        # Re-anchor the rotation vectors when a camera has turned far from its reference.
        _pack(R, Rref, tx, ty, eta, s, focal, pts, sc, mode, gz)
        big = False
        for k in range(K):
            if gz[3 * k] ** 2 + gz[3 * k + 1] ** 2 + gz[3 * k + 2] ** 2 > 1.5**2:
                big = True
        if big:
            Rref[:] = R
            _pack(R, Rref, tx, ty, eta, s, focal, pts, sc, mode, gz)
            have_prev = False
            count = 0
        r_plain = rms(R, tx, ty, eta, s, pts, cam, pt, x, y)
        if not np.isfinite(r_plain) and not np.all(np.isfinite(gz)):
            status = 2
            break
        f = gz - z
        if history_size > 0 and have_prev:
            dF[head] = f - f_prev
            dG[head] = gz - g_prev
            head = (head + 1) % m_max
            count = min(count + 1, m_max)
        f_prev[:] = f
        g_prev[:] = gz
        have_prev = True
        r_new = r_plain
        z[:] = gz
        if history_size > 0 and count > 0:
            Fm = dF[:count]
            A = Fm @ Fm.T
            reg = 1e-10 * np.trace(A) + 1e-300
            for j in range(count):
                A[j, j] += reg
            gamma = np.linalg.solve(A, Fm @ f)
            za = gz - dG[:count].T @ gamma
            _unpack(za, Rref, sc, mode, R2, tx2, ty2, eta2, s2, f2, pts2)
            ok = True
            for k in range(K):
                if not (eta2[k] > 0.0 and s2[k] > 0.0):
                    ok = False
            r_acc = rms(R2, tx2, ty2, eta2, s2, pts2, cam, pt, x, y) if ok else np.inf
            if r_acc <= r_plain:
                z[:] = za
                r_new = r_acc
                R[:] = R2
                tx[:], ty[:], eta[:], s[:], focal[:], pts[:] = tx2, ty2, eta2, s2, f2, pts2
            else:
                rejected += 1
                # A rejected mix means the stored differences no longer describe the map
                # locally: restart the history from this plain sweep.
                count = 0
                head = 0
        history[it] = r_new
        if not np.isfinite(r_new):
            status = 2
            break
        if abs(history[it - 1] - r_new) <= rtol * r_new + atol:
            status = 0
            break
    return it, status, rejected
