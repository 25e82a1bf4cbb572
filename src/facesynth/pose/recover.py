"""Pose recovery from marked photographs: the entry point (§2.1, Appendix A)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import get_args

import numpy as np

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.errors import DegenerateDataError, InputError
from facesynth.geometry import similarity_align
from facesynth.pose.bundle import (
    DEFAULT_PRIOR_SIGMA,
    BundleInfo,
    RobustLoss,
    bundle_adjust,
    focal_uncertainty,
    undistort_k1,
)
from facesynth.pose.init import hint_consistency, initial_state
from facesynth.pose.paper import PaperSolveInfo, solve_paper
from facesynth.pose.problem import FOCAL_MODES, FocalMode, PoseProblem, build_problem
from facesynth.pose.result import Method, PoseFailure, PoseResult
from facesynth.pose.state import PoseState
from facesynth.rotation import angle_between_deg, view_direction
from facesynth.template import Template, load_template
from facesynth.typing import F64

__all__ = ["DEFAULT_MAX_RMS_PX", "recover_pose"]

# A camera whose marks reproject worse than this (pixels RMS) is reported as a poor fit: hand
# marking errs by a pixel or two, lens distortion by a few more.
DEFAULT_MAX_RMS_PX = 10.0
# A view hint explaining its image this many times worse than the best affine camera is named
# as the likely culprit when a solve fails (see hint_consistency).
SUSPECT_HINT_RATIO = 8.0
# A focal length whose standard deviation exceeds this fraction of itself is not determined by
# the photographs; the result is then reported as ill-conditioned.
MAX_RELATIVE_FOCAL_STD = 1.0
# Marking noise assumed for uncertainties when the fit itself is better than this (pixels).
MIN_SIGMA_PX = 0.5
# Anderson history length of the accelerated paper iteration (0 = the paper's plain iteration).
DEFAULT_ACCELERATION = 10


def recover_pose(
    annotations: Annotations,
    template: Template | None = None,
    *,
    method: Method = "lm",
    focal_mode: FocalMode = "per-camera",
    known_focal_px: Mapping[str, float] | None = None,
    loss: RobustLoss = "linear",
    loss_scale_px: float = 1.0,
    prior_sigma: float = DEFAULT_PRIOR_SIGMA,
    shape_sigma: float | None = None,
    max_iterations: int = 3000,
    rtol: float = 1e-7,
    acceleration: int = DEFAULT_ACCELERATION,
    max_rms_px: float = DEFAULT_MAX_RMS_PX,
    start_cameras: Mapping[str, Camera] | None = None,
    focal_prior_px: Mapping[str, float] | None = None,
    estimate_k1: bool = False,
) -> PoseResult:
    """Recover every camera's pose and focal length and the 3D marked points.

    Starts from each image's view hint and the template's shape, iterates the five linear
    stages of §2.1 (:mod:`facesynth.pose.paper`; compiled, and by default Anderson-accelerated
    with every accelerated step checked against the plain one), fixes the similarity gauge by
    aligning the points to the template, and with ``method="lm"`` refines everything jointly
    (:func:`facesynth.pose.bundle.bundle_adjust`).

    Args:
        annotations: the marked photographs; only points with ``use="pose"`` take part.
        template: the generic head (default: ICT-FaceKit from the data root).
        method: ``"paper"`` (§2.1 alone) or ``"lm"`` (§2.1, then bundle adjustment).
        focal_mode: ``"per-camera"`` (each image its own unknown focal length, the paper's
            setting), ``"shared"`` (one unknown for all) or ``"fixed"`` (known for every image,
            from ``known_focal_px`` or the annotations' ``focal_px``).
        known_focal_px: image name -> focal length in pixels; overrides the annotations.
        loss, loss_scale_px: robust loss of the bundle adjustment (``method="lm"``).
        prior_sigma: depth prior of single-view points in the bundle adjustment, world units.
        shape_sigma: with a value, the bundle adjustment also holds every point within about
            this distance of the template (:func:`facesynth.pose.bundle.bundle_adjust`); use it
            for detected landmarks in narrowly spaced views.
        max_iterations: cap on the paper's sweeps.
        rtol: the paper's iteration stops when the RMS changes by less than ``rtol * RMS``.
        acceleration: Anderson history of the paper's iteration; 0 runs it unaccelerated.
        max_rms_px: a camera reprojecting worse than this is reported as a ``poor_fit`` failure.
        start_cameras: image name -> starting camera in the template's frame (e.g. from
            :func:`facesynth.pose.resection.resect_cameras`), used instead of the view hints
            for the images it names (their focal lengths start the unknown ones).
        focal_prior_px: image name -> a prior focal length (e.g. from EXIF): the bundle
            adjustment holds the unknown focal lengths within about 10 % of it (beyond the paper;
            a photograph's perspective alone determines its focal length poorly).
        estimate_k1: with ``method="lm"``, also estimate one radial distortion coefficient for
            all photographs (``result.k1``; OpenCV's ``k1``, principal point at the centre). The
            cameras returned are then pinholes for the marks undistorted by it, and the RMS
            figures are measured there.

    Returns:
        A :class:`PoseResult`. Ill-conditioned or inconsistent data yields a result whose
        ``failure`` says why; it never holds NaN cameras.

    Raises:
        InputError (and subclasses): bad arguments, fewer than 2 images with points, an image
            with too few points, coplanar marked vertices, missing known focal lengths.
    """
    if method not in get_args(Method):
        raise InputError(f"method: expected 'paper' or 'lm', got {method!r}")
    if focal_mode not in FOCAL_MODES:
        raise InputError(f"focal_mode: expected one of {FOCAL_MODES}, got {focal_mode!r}")
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise InputError(f"max_iterations: expected a positive integer, got {max_iterations!r}")
    if acceleration < 0:
        raise InputError(f"acceleration: expected a history length >= 0, got {acceleration}")
    tmpl = load_template() if template is None else template
    problem = build_problem(annotations, tmpl.vertices, focal_mode=focal_mode)
    problem = _with_known_focal(problem, annotations, focal_mode, known_focal_px)

    state = initial_state(problem, focal_mode)
    if start_cameras is not None:
        _apply_start(state, problem, start_cameras, focal_mode)
    names = problem.image_names
    bad = [names[k] for k in range(problem.n_cameras) if not state.s[k] > 0]
    if bad:
        return _failed(
            problem,
            method,
            focal_mode,
            PoseFailure(
                "bad_hint",
                f"image {bad[0]!r}: its marks are mirrored relative to the template seen from the "
                f"view hint (azimuth {problem.azimuth_deg[names.index(bad[0])]:g} deg); check the hint",
                bad[0],
            ),
        )

    info = solve_paper(
        problem,
        state,
        focal_mode=focal_mode,
        max_iterations=max_iterations,
        rtol=rtol,
        acceleration=acceleration,
    )
    iterations, stopped = info.iterations, info.stopped_because
    if stopped in ("singular", "non_finite") or not state.is_finite() or np.any(state.eta <= 0):
        return _failed(
            problem,
            method,
            focal_mode,
            PoseFailure(
                "singular" if stopped == "singular" else "non_finite",
                "the paper's iteration diverged or a camera's or point's linear system became "
                "singular; the view hints or marks are probably inconsistent",
            ),
            iterations,
        )
    try:
        state.transform_world(similarity_align(state.points, problem.initial_points))
    except DegenerateDataError as exc:
        return _failed(problem, method, focal_mode, PoseFailure("singular", str(exc)), iterations)
    xy = problem.centred_xy()
    paper_rms = _rms(state, problem, xy)
    bundle_info = None
    if method == "lm":
        refined, bundle_info = bundle_adjust(
            problem,
            state,
            focal_mode=focal_mode,
            prior_sigma=prior_sigma,
            shape_sigma=shape_sigma,
            focal_prior_px=None
            if focal_prior_px is None
            else np.array([focal_prior_px.get(n, np.nan) for n in problem.image_names], dtype=np.float64),
            loss=loss,
            loss_scale_px=loss_scale_px,
            estimate_k1=estimate_k1,
        )
        if refined.is_finite() and np.all(refined.eta > 0) and np.all(refined.s > 0):
            state = refined
            if estimate_k1 and bundle_info.k1:
                focal = (state.s / state.eta)[problem.obs_cam]
                centre = np.stack([problem.cx[problem.obs_cam], problem.cy[problem.obs_cam]], axis=1)
                problem = replace(problem, obs_xy=undistort_k1(xy, bundle_info.k1, focal) + centre)
                xy = problem.centred_xy()
    failure = _check(state, problem, tmpl, xy, max_rms_px)
    if failure is not None:
        failure = _blame_hint(problem, failure)
    sigma = max(_rms(state, problem, xy), MIN_SIGMA_PX)
    focal_std = focal_uncertainty(problem, state, focal_mode=focal_mode, sigma_px=sigma)
    if failure is None:
        failure = _check_conditioning(problem, state, focal_mode, focal_std, sigma)
    return _result(
        state,
        problem,
        method,
        focal_mode,
        info,
        paper_rms,
        bundle_info,
        focal_std,
        failure,
    )


def _apply_start(
    state: PoseState, problem: PoseProblem, cameras: Mapping[str, Camera], focal_mode: FocalMode
) -> None:
    """Overwrite the hint-based start of the named images with the given cameras."""
    for k, name in enumerate(problem.image_names):
        cam = cameras.get(name)
        if cam is None:
            continue
        if not cam.t[2] > 0:
            raise InputError(f"start_cameras[{name!r}]: the camera must look at the head (t_z > 0)")
        f = cam.f if focal_mode != "fixed" else float(problem.focal_known[k])
        state.R[k] = cam.R
        state.tx[k], state.ty[k] = cam.t[0], cam.t[1]
        state.eta[k] = 1.0 / cam.t[2]
        state.s[k] = f * state.eta[k]
    if focal_mode == "shared":
        # One focal length for all: the geometric mean of the starting ones.
        f_all = float(np.exp(np.mean(np.log(state.s / state.eta))))
        state.s[:] = f_all * state.eta


def _check_conditioning(
    problem: PoseProblem, state: PoseState, focal_mode: FocalMode, focal_std: F64, sigma: float
) -> PoseFailure | None:
    relative = focal_std / state.focal
    k = int(np.argmax(relative))
    if not relative[k] > MAX_RELATIVE_FOCAL_STD:
        return None
    name = problem.image_names[k]
    hint = (
        "two views whose optical axes meet cannot fix unknown focal lengths; "
        if problem.n_cameras == 2
        else ""
    )
    remedy = "add a view, or give known focal lengths (pose --focal-mode fixed)"
    if focal_mode == "per-camera":
        remedy += " or share one (--focal-mode shared)"
    return PoseFailure(
        "ill_conditioned",
        f"image {name!r}: its focal length is not determined by the marks (±{relative[k]:.0%} for "
        f"{sigma:.2g} px marking error); {hint}{remedy}",
        name,
    )


def _blame_hint(problem: PoseProblem, failure: PoseFailure) -> PoseFailure:
    """Replace a failure by ``bad_hint`` naming the image whose view hint fits its marks worst,
    when that hint is clearly inconsistent; otherwise keep the failure as it is."""
    score = hint_consistency(problem)
    k = int(np.argmax(score))
    if score[k] < SUSPECT_HINT_RATIO:
        return failure
    name = problem.image_names[k]
    return PoseFailure(
        "bad_hint",
        f"image {name!r}: its view hint (azimuth {problem.azimuth_deg[k]:g} deg, elevation "
        f"{problem.elevation_deg[k]:g} deg) does not match its marks ({score[k]:.0f}x worse than "
        f"an unconstrained fit, and the solve failed: {failure.reason}); fix the hint",
        name,
    )


def _with_known_focal(
    problem: PoseProblem,
    annotations: Annotations,
    focal_mode: FocalMode,
    known: Mapping[str, float] | None,
) -> PoseProblem:
    focal = problem.focal_known.copy()
    for name, value in (known or {}).items():
        if name not in annotations.images:
            raise InputError(f"known_focal_px: unknown image {name!r}")
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"known_focal_px[{name!r}]: expected a positive focal length, got {value}")
        if name in problem.image_names:
            focal[problem.image_names.index(name)] = float(value)
    if focal_mode == "fixed":
        missing = [n for n, f in zip(problem.image_names, focal, strict=True) if not np.isfinite(f)]
        if missing:
            raise InputError(
                f"focal_mode 'fixed' needs a known focal length for every image; missing for "
                f"{missing} (give focal_px in the annotations or an intrinsics file)"
            )
    return replace(problem, focal_known=focal)


def _rms(state: PoseState, problem: PoseProblem, xy: F64) -> float:
    r = state.residuals(problem, xy)
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def _camera_rms(state: PoseState, problem: PoseProblem, xy: F64) -> F64:
    r = state.residuals(problem, xy)
    sq = np.bincount(problem.obs_cam, np.sum(r * r, axis=1), minlength=problem.n_cameras)
    return np.sqrt(sq / problem.points_per_camera())


def _check(
    state: PoseState, problem: PoseProblem, template: Template, xy: F64, max_rms_px: float
) -> PoseFailure | None:
    """Sanity checks a user would otherwise find out about the hard way."""
    names = problem.image_names
    depth = state.depth_factors(problem)
    behind = np.bincount(problem.obs_cam, depth <= 0, minlength=problem.n_cameras)
    for k in np.nonzero(behind)[0].tolist():
        return PoseFailure(
            "behind_camera",
            f"image {names[k]!r}: {behind[k]} marked point(s) end up behind the camera; "
            "check its view hint and marks",
            names[k],
        )
    cameras = state.cameras(problem)
    normals = template.normals[problem.vertex_ids]
    for k, cam in enumerate(cameras):
        sel = problem.obs_pt[problem.obs_cam == k]
        to_cam = cam.centre - state.points[sel]
        facing = np.einsum("ij,ij->i", normals[sel], to_cam) > 0
        if facing.mean() < 0.5:
            return PoseFailure(
                "not_facing",
                f"image {names[k]!r}: the recovered camera sees {np.sum(~facing)} of its "
                f"{len(sel)} marked points from behind the head; the view hint "
                f"(azimuth {problem.azimuth_deg[k]:g} deg) or the marks are probably wrong",
                names[k],
            )
    per_cam = _camera_rms(state, problem, xy)
    worst = int(np.argmax(per_cam))
    if per_cam[worst] > max_rms_px:
        return PoseFailure(
            "poor_fit",
            f"image {names[worst]!r}: its marks reproject with {per_cam[worst]:.1f} px RMS (limit "
            f"{max_rms_px:g} px); a mark may be on the wrong vertex or the view hint far off",
            names[worst],
        )
    return None


def _hint_deviation(state: PoseState, problem: PoseProblem) -> dict[str, float]:
    out: dict[str, float] = {}
    hinted = view_direction(problem.azimuth_deg, problem.elevation_deg)
    for k, cam in enumerate(state.cameras(problem)):
        d = cam.centre - state.points.mean(axis=0)
        out[problem.image_names[k]] = float(angle_between_deg(d, hinted[k]))
    return out


def _result(
    state: PoseState,
    problem: PoseProblem,
    method: Method,
    focal_mode: FocalMode,
    info: PaperSolveInfo,
    paper_rms: float,
    bundle_info: BundleInfo | None,
    focal_std: F64,
    failure: PoseFailure | None,
) -> PoseResult:
    xy = problem.centred_xy()
    cameras = dict(zip(problem.image_names, state.cameras(problem), strict=True))
    per_cam = _camera_rms(state, problem, xy)
    return PoseResult(
        cameras=cameras,
        points={int(v): state.points[j].copy() for j, v in enumerate(problem.vertex_ids)},
        point_views={
            int(v): int(n) for v, n in zip(problem.vertex_ids, problem.views_per_point(), strict=True)
        },
        rms_px=_rms(state, problem, xy),
        camera_rms_px={n: float(r) for n, r in zip(problem.image_names, per_cam, strict=True)},
        method=method,
        focal_mode=focal_mode,
        paper_iterations=info.iterations,
        paper_converged=info.converged,
        paper_rms_px=paper_rms,
        bundle=bundle_info,
        hint_deviation_deg=_hint_deviation(state, problem),
        focal_std_px=dict(zip(problem.image_names, map(float, focal_std), strict=True)),
        failure=failure,
    )


def _failed(
    problem: PoseProblem,
    method: Method,
    focal_mode: FocalMode,
    failure: PoseFailure,
    iterations: int = 0,
) -> PoseResult:
    """A result with no cameras: nothing trustworthy (and nothing NaN) to hand back."""
    failure = _blame_hint(problem, failure)
    return PoseResult(
        cameras={},
        points={},
        point_views={},
        rms_px=float("inf"),
        camera_rms_px={},
        method=method,
        focal_mode=focal_mode,
        paper_iterations=iterations,
        paper_converged=False,
        paper_rms_px=float("inf"),
        failure=failure,
    )
