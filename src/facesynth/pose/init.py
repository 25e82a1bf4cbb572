"""Initial cameras and points for pose recovery (§2.1: "a rough knowledge of the camera
positions ... and of the 3D shape (given by the generic head model)")."""

from __future__ import annotations

import numpy as np

from facesynth.pose.problem import FocalMode, PoseProblem
from facesynth.pose.state import PoseState
from facesynth.rotation import view_rotation
from facesynth.typing import F64

__all__ = ["DEFAULT_FOCAL_FACTOR", "START_FOCAL_FACTORS", "hint_consistency", "initial_state"]

# The one focal-length guess for an unknown lens, in units of the image's larger side: about a
# 50 mm lens on a full-frame sensor. The initial camera distance of every solve depends on it,
# and the rough view hints guessed from detected landmarks
# (:func:`facesynth.pose.photos.hint_from_landmarks`).
DEFAULT_FOCAL_FACTOR = 1.4
# Focal lengths (same units) the resection starts are made at when none is known: from a
# wide-angle phone lens (about 0.8) to a portrait telephoto (about 3).
START_FOCAL_FACTORS = (0.9, 1.5, 2.5)


def initial_state(problem: PoseProblem, focal_mode: FocalMode) -> PoseState:
    """Cameras from the view hints and points from the template.

    Each camera's rotation comes from its image's view hint. Its image scale and offset come
    from a scaled-orthographic fit of the template points to the marks (a 3-unknown linear least
    squares per camera: ``x = s r_x . p + s t_x``); the rough distance then follows from an
    assumed focal length, ``eta = s / f`` (the known one when given).
    """
    K = problem.n_cameras
    R = np.stack([view_rotation(problem.azimuth_deg[k], problem.elevation_deg[k]) for k in range(K)])
    pts = problem.initial_points.copy()
    c, i = problem.obs_cam, problem.obs_pt
    xy = problem.centred_xy()
    q = np.einsum("mij,mj->mi", R[c], pts[i])
    s = np.empty(K)
    tx = np.empty(K)
    ty = np.empty(K)
    for k in range(K):
        sel = c == k
        n = int(sel.sum())
        A = np.zeros((2 * n, 3))
        A[:n, 0], A[:n, 1] = q[sel, 0], 1.0
        A[n:, 0], A[n:, 2] = q[sel, 1], 1.0
        b = np.concatenate([xy[sel, 0], xy[sel, 1]])
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        s[k] = sol[0]
        tx[k], ty[k] = sol[1] / sol[0], sol[2] / sol[0]
    default_f = DEFAULT_FOCAL_FACTOR * np.maximum(problem.width, problem.height).astype(np.float64)
    f0 = np.where(np.isfinite(problem.focal_known), problem.focal_known, default_f)
    if focal_mode == "shared":
        known = problem.focal_known[np.isfinite(problem.focal_known)]
        f0[:] = float(known[0]) if known.size else float(np.exp(np.mean(np.log(default_f))))
    eta = s / f0
    return PoseState(R=R, tx=tx, ty=ty, eta=eta, s=s, points=pts)


def hint_consistency(problem: PoseProblem) -> F64:
    """(K,) how much worse each view hint explains its image than the best affine camera.

    For each image: the RMS residual of the scaled-orthographic fit with the hinted rotation
    (as in :func:`initial_state`), divided by the RMS residual of an unconstrained affine camera
    ``x = A p + b`` fitted to the same marks (plus 1 % of the marks' spread, so exact data does
    not divide by zero). A hint within a few tens of degrees scores below about 5; a hint that
    is half a turn off scores far higher.
    """
    K = problem.n_cameras
    c, i = problem.obs_cam, problem.obs_pt
    xy = problem.centred_xy()
    pts = problem.initial_points
    out = np.empty(K)
    for k in range(K):
        sel = c == k
        n = int(sel.sum())
        R = view_rotation(problem.azimuth_deg[k], problem.elevation_deg[k])
        q = pts[i[sel]] @ R.T
        A = np.zeros((2 * n, 3))
        A[:n, 0], A[:n, 1] = q[:, 0], 1.0
        A[n:, 0], A[n:, 2] = q[:, 1], 1.0
        b = np.concatenate([xy[sel, 0], xy[sel, 1]])
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        hint_rms = np.sqrt(np.mean((A @ sol - b) ** 2))
        H = np.concatenate([pts[i[sel]], np.ones((n, 1))], axis=1)
        aff, *_ = np.linalg.lstsq(H, xy[sel], rcond=None)
        affine_rms = np.sqrt(np.mean((H @ aff - xy[sel]) ** 2))
        spread = np.sqrt(np.mean((xy[sel] - xy[sel].mean(axis=0)) ** 2))
        out[k] = hint_rms / (affine_rms + 0.01 * spread)
    return out
