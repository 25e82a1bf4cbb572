"""Compiled rows of the tracker's photometric term (:mod:`facesynth.rig.photometric`): for
every surface sample, in one pass, its position at the current weights and head pose, whether
it faces the camera, its projection, the blurred frame's grey level and gradient there
(bilinear, the image's edges held, as ``scipy.ndimage.map_coordinates(order=1,
mode="nearest")``), and its row of the Gauss-Newton Jacobian. The NumPy version this replaces
spent 8 ms a step on 4000 samples, most of it copying the samples' shape motion for each
product; this one reads each sample's motion once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from facesynth._numba import numba
from facesynth.typing import F64, I64

__all__ = ["photo_rows"]


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def photo_rows(
    points: F64,
    deltas_t: F64,
    normals: F64,
    w: F64,
    R: F64,
    t: F64,
    R_cam: F64,
    t_cam: F64,
    f: float,
    cx: float,
    cy: float,
    grey: F64,
    gx: F64,
    gy: F64,
    ref: F64,
    seen: NDArray[np.bool_],
    min_facing: float,
    J: F64,
    r: F64,
    index: I64,
) -> int:
    """Fill the first ``n`` rows of ``J`` (N, 6 + S) and ``r`` (N,) and ``index`` (N,) (which
    sample each row is), returning ``n``: the samples ``seen`` at the calibration that face the
    camera now (cosine of normal and ray above ``min_facing``).

    A sample at ``X = points[i] + deltas_t[i] @ w`` (rig frame, ``deltas_t`` (N, 3, S)) lies at
    ``X_w = R X + t`` in the cameras' frame and at ``c = R_cam X_w + t_cam`` in the camera's.
    Its residual is ``ref[i]`` minus the grey level at its pixel; its row is the grey level's
    gradient ``g`` (1, 2) times ``d pixel / d c`` times ``R_cam``, which gives ``d grey / d X_w``
    (``q``), then ``[ (X_w - t) x q, q, (R^T q) . deltas_t[i, :, s] ]``: a small rotation
    ``X_w <- X_w + omega x (X_w - t)`` about the head, a shift, each shape.
    """
    N = points.shape[0]
    S = w.shape[0]
    H = grey.shape[0]
    W = grey.shape[1]
    centre = -(R_cam.T @ t_cam)
    n = 0
    for i in range(N):
        if not seen[i]:
            continue
        X0 = points[i, 0]
        X1 = points[i, 1]
        X2 = points[i, 2]
        for s in range(S):
            ws = w[s]
            if ws != 0.0:
                X0 += ws * deltas_t[i, 0, s]
                X1 += ws * deltas_t[i, 1, s]
                X2 += ws * deltas_t[i, 2, s]
        a0 = R[0, 0] * X0 + R[0, 1] * X1 + R[0, 2] * X2
        a1 = R[1, 0] * X0 + R[1, 1] * X1 + R[1, 2] * X2
        a2 = R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2
        w0, w1, w2 = a0 + t[0], a1 + t[1], a2 + t[2]
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        m0 = R[0, 0] * nx + R[0, 1] * ny + R[0, 2] * nz
        m1 = R[1, 0] * nx + R[1, 1] * ny + R[1, 2] * nz
        m2 = R[2, 0] * nx + R[2, 1] * ny + R[2, 2] * nz
        d0, d1, d2 = centre[0] - w0, centre[1] - w1, centre[2] - w2
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not (m0 * d0 + m1 * d1 + m2 * d2 > min_facing * norm):
            continue
        c0 = R_cam[0, 0] * w0 + R_cam[0, 1] * w1 + R_cam[0, 2] * w2 + t_cam[0]
        c1 = R_cam[1, 0] * w0 + R_cam[1, 1] * w1 + R_cam[1, 2] * w2 + t_cam[1]
        c2 = R_cam[2, 0] * w0 + R_cam[2, 1] * w1 + R_cam[2, 2] * w2 + t_cam[2]
        u = f * c0 / c2 + cx
        v = f * c1 / c2 + cy
        # Bilinear with the edges held: the coordinate clamped into the image.
        uu = min(max(u, 0.0), W - 1.0)
        vv = min(max(v, 0.0), H - 1.0)
        x0 = min(math.floor(uu), max(W - 2, 0))
        y0 = min(math.floor(vv), max(H - 2, 0))
        x1 = min(x0 + 1, W - 1)
        y1 = min(y0 + 1, H - 1)
        ax = uu - x0
        ay = vv - y0
        k00 = (1.0 - ax) * (1.0 - ay)
        k01 = ax * (1.0 - ay)
        k10 = (1.0 - ax) * ay
        k11 = ax * ay
        g_val = k00 * grey[y0, x0] + k01 * grey[y0, x1] + k10 * grey[y1, x0] + k11 * grey[y1, x1]
        gxv = k00 * gx[y0, x0] + k01 * gx[y0, x1] + k10 * gx[y1, x0] + k11 * gx[y1, x1]
        gyv = k00 * gy[y0, x0] + k01 * gy[y0, x1] + k10 * gy[y1, x0] + k11 * gy[y1, x1]
        # d grey / d c, then through R_cam: d grey / d X_w.
        e0 = gxv * f / c2
        e1 = gyv * f / c2
        e2 = -(gxv * f * c0 + gyv * f * c1) / (c2 * c2)
        q0 = e0 * R_cam[0, 0] + e1 * R_cam[1, 0] + e2 * R_cam[2, 0]
        q1 = e0 * R_cam[0, 1] + e1 * R_cam[1, 1] + e2 * R_cam[2, 1]
        q2 = e0 * R_cam[0, 2] + e1 * R_cam[1, 2] + e2 * R_cam[2, 2]
        # Rotation about the head's centre: (X_w - t) x q.
        J[n, 0] = a1 * q2 - a2 * q1
        J[n, 1] = a2 * q0 - a0 * q2
        J[n, 2] = a0 * q1 - a1 * q0
        J[n, 3] = q0
        J[n, 4] = q1
        J[n, 5] = q2
        p0 = R[0, 0] * q0 + R[1, 0] * q1 + R[2, 0] * q2
        p1 = R[0, 1] * q0 + R[1, 1] * q1 + R[2, 1] * q2
        p2 = R[0, 2] * q0 + R[1, 2] * q1 + R[2, 2] * q2
        for s in range(S):
            J[n, 6 + s] = p0 * deltas_t[i, 0, s] + p1 * deltas_t[i, 1, s] + p2 * deltas_t[i, 2, s]
        r[n] = ref[i] - g_val
        index[n] = i
        n += 1
    return n
