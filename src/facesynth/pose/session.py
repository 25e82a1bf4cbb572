"""One camera model for a whole session: cameras shared by every expression (beyond the paper).

The paper recovers each expression's cameras from that expression's photographs alone (§2.1).
When the expressions were photographed with the same cameras, that throws information away:
each expression then settles on its own focal lengths (on the UTwente rig, five expressions of
one rig gave focal lengths 13-44 % off and up to 28 % apart from each other;
``benchmarks/accuracy_rig.py``). :func:`recover_session_pose` refines the per-expression
solutions jointly under one of two session models:

* ``"same-intrinsics"``: a camera named ``V`` in one expression is the same camera (lens and
  focal length) as ``V`` in every other. The focal lengths are unknowns of the session, one per
  camera name (``focal_mode="per-camera"``) or one for all (``"shared"``); every photograph keeps
  its own pose.
* ``"fixed-rig"``: moreover the cameras did not move relative to each other (a fixed rig): the
  pose of camera ``V`` relative to a reference camera is one unknown of the session, and each
  expression only adds where the head was in front of the rig (the rigid motion from the
  expression's template frame to the reference camera's frame).

The unknowns are solved by a bundle adjustment of Eq. (1)'s reprojection error over every
photograph of every expression (:func:`scipy.optimize.least_squares`, trust-region reflective,
a robust loss, the Jacobian by finite differences over its block-sparse pattern). Each
expression keeps its own 3D points (the face changes with the expression), held near the
template's shape as in :func:`facesynth.pose.recover_photo_pose`; that prior, in the template's
frame, also fixes each expression's similarity gauge.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import numpy as np
import scipy.sparse
from scipy.optimize import least_squares

from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError, InsufficientDataError
from facesynth.pose.bundle import RobustLoss
from facesynth.pose.photos import HUBER_PX, SHAPE_SIGMA_CM, SHAPE_SIGMA_KNOWN_FOCAL_CM, PhotoPoseResult
from facesynth.pose.problem import FOCAL_MODES, FocalMode, PoseProblem, build_problem
from facesynth.pose.result import PoseFailure
from facesynth.rotation import rodrigues, skew, so3_left_jacobian
from facesynth.template import Template
from facesynth.typing import F64, I64

__all__ = [
    "CAMERA_MODELS",
    "CameraModel",
    "RigCamera",
    "SessionPoseOptions",
    "SessionPoseResult",
    "recover_session_pose",
]

CameraModel = Literal["per-photo", "same-intrinsics", "fixed-rig"]
CAMERA_MODELS: tuple[CameraModel, ...] = get_args(CameraModel)

# A solution whose marks reproject worse than this (RMS over one photograph) is not trusted.
MAX_RMS_PX = 20.0
# An expression whose marks reproject worse than max(MISFIT_FACTOR x, MISFIT_MIN_PX +) its own
# solution's RMS does not fit the session's model. Measured: the UTwente rig's five expressions
# rise from 0.43-0.69 px alone to 0.45-0.76 px under one fixed rig; one synthetic expression with
# its left and right photographs swapped rises from 0.70 to 3.08 px.
MISFIT_FACTOR = 2.0
MISFIT_MIN_PX = 1.0
# Up to this many unknowns (about 10 expressions of 3 photographs) the trust-region steps are
# solved exactly (dense SVD); above it iteratively on the sparse Jacobian (LSMR), which
# converges far more slowly here (not within 2000 evaluations on the 5 UTwente expressions).
DENSE_LIMIT = 2500


@dataclass(frozen=True)
class SessionPoseOptions:
    """How :func:`recover_session_pose` solves.

    Attributes:
        camera_model: ``"same-intrinsics"`` or ``"fixed-rig"`` (see the module's docstring;
            ``"per-photo"`` has nothing to share and is refused).
        focal_mode: ``"shared"`` (one unknown focal length for every photograph of the
            session), ``"per-camera"`` (one per camera name) or ``"fixed"`` (known, from
            ``known_focal_px``).
        known_focal_px: camera name -> focal length in pixels (a calibration); needed with
            ``"fixed"``.
        exif_focal_px: expression -> camera name -> the photograph's EXIF focal length in
            pixels: a prior of about ``focal_prior_sigma`` (log) on that camera's focal length.
        shape_sigma_cm: how far (cm) each expression's points may stray from the template's
            shape (:data:`facesynth.pose.photos.SHAPE_SIGMA_CM`; the known-focal value with
            ``"fixed"``).
        loss, loss_scale_px: the robust loss on the pixel residuals and its scale.
        focal_prior_sigma: standard deviation of the EXIF prior, in log focal length.
        max_evaluations: cap on residual evaluations.
    """

    camera_model: CameraModel = "same-intrinsics"
    focal_mode: FocalMode = "shared"
    known_focal_px: Mapping[str, float] | None = None
    exif_focal_px: Mapping[str, Mapping[str, float]] | None = None
    shape_sigma_cm: float | None = None
    loss: RobustLoss = "huber"
    loss_scale_px: float = HUBER_PX
    focal_prior_sigma: float = 0.1
    max_evaluations: int = 400

    def __post_init__(self) -> None:
        if self.camera_model not in ("same-intrinsics", "fixed-rig"):
            raise InputError(
                f"camera_model: expected 'same-intrinsics' or 'fixed-rig' (nothing is shared with "
                f"'per-photo'), got {self.camera_model!r}"
            )
        if self.focal_mode not in FOCAL_MODES:
            raise InputError(f"focal_mode: expected one of {FOCAL_MODES}, got {self.focal_mode!r}")
        if self.focal_mode == "fixed" and not self.known_focal_px:
            raise InputError("known_focal_px: focal_mode 'fixed' needs the known focal lengths")
        for name in ("loss_scale_px", "focal_prior_sigma"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a positive number, got {value!r}")
        if self.shape_sigma_cm is not None and not (
            np.isfinite(self.shape_sigma_cm) and self.shape_sigma_cm > 0
        ):
            raise InputError(f"shape_sigma_cm: expected a positive length, got {self.shape_sigma_cm!r}")
        if not (isinstance(self.max_evaluations, int) and self.max_evaluations > 0):
            raise InputError(f"max_evaluations: expected a positive integer, got {self.max_evaluations!r}")

    @property
    def shape_sigma(self) -> float:
        if self.shape_sigma_cm is not None:
            return self.shape_sigma_cm
        return SHAPE_SIGMA_KNOWN_FOCAL_CM if self.focal_mode == "fixed" else SHAPE_SIGMA_CM


@dataclass(frozen=True, eq=False)
class RigCamera:
    """A camera's pose relative to the rig's reference camera (``"fixed-rig"``).

    ``X_cam = R_cam_ref @ X_ref + t_cam_ref`` (template units, cm); the reference camera itself
    has the identity.
    """

    R_cam_ref: F64
    t_cam_ref: F64


@dataclass(frozen=True, eq=False)
class SessionPoseResult:
    """What :func:`recover_session_pose` found.

    Attributes:
        cameras: expression -> camera name -> Camera (each expression in its template frame).
        points: expression -> template vertex id -> (3,) float64 recovered position.
        rms_px: RMS reprojection error over every mark of the session.
        expression_rms_px: expression -> RMS reprojection error of its marks.
        start_rms_px: expression -> RMS of its own (per-expression) solution, for comparison.
        focal_px: focal group -> focal length (``"all"`` with ``focal_mode="shared"``, else
            each camera name).
        rig: camera name -> pose relative to ``reference`` (``"fixed-rig"`` only, else empty).
        reference: the rig's reference camera (``"fixed-rig"``), else None.
        camera_model, focal_mode: how it was solved.
        converged, message: the optimiser's report.
        failure: None when every check passed, else why the solution is not to be trusted.
    """

    cameras: dict[str, dict[str, Camera]]
    points: dict[str, dict[int, F64]]
    rms_px: float
    expression_rms_px: dict[str, float]
    start_rms_px: dict[str, float]
    focal_px: dict[str, float]
    camera_model: CameraModel
    focal_mode: FocalMode
    converged: bool
    message: str
    rig: dict[str, RigCamera] = field(default_factory=dict)
    reference: str | None = None
    failure: PoseFailure | None = None

    @property
    def ok(self) -> bool:
        return self.failure is None

    def camera_set(self, expression: str) -> CameraSet:
        """One expression's cameras and points as a ``facesynth/cameras@1`` document."""
        if expression not in self.cameras:
            raise InputError(f"expression: expected one of {sorted(self.cameras)}, got {expression!r}")
        extra: dict[str, object] = {
            "method": "session",
            "camera_model": self.camera_model,
            "focal_mode": self.focal_mode,
            "session_expressions": sorted(self.cameras),
            "session_rms_px": self.rms_px,
        }
        if self.reference is not None:
            extra["rig_reference"] = self.reference
        return CameraSet(
            cameras=self.cameras[expression],
            points=self.points[expression],
            rms_px=self.expression_rms_px[expression],
            extra=extra,
        )


@dataclass(frozen=True, eq=False)
class _Layout:
    """Index arrays of the stacked session problem (C photographs, P points, M marks)."""

    expressions: tuple[str, ...]
    problems: tuple[PoseProblem, ...]
    cam_expr: I64  # (C,) expression of each photograph
    cam_name: tuple[str, ...]  # (C,) camera name of each photograph
    cam_group: I64  # (C,) focal group, -1 with known focal lengths
    groups: tuple[str, ...]
    cam_view: I64  # (C,) rig camera index (fixed-rig), into ``views``
    views: tuple[str, ...]
    obs_cam: I64  # (M,)
    obs_pt: I64  # (M,)
    xy: F64  # (M, 2) centred marks
    prior: F64  # (P, 3) template positions
    pt_offset: I64  # (E + 1,) first point of each expression
    cx: F64
    cy: F64
    width: I64
    height: I64


def _layout(
    starts: Mapping[str, PhotoPoseResult], template: Template, options: SessionPoseOptions
) -> _Layout:
    expressions = tuple(starts)
    problems = tuple(
        build_problem(
            starts[e].annotations,
            template.vertices,
            focal_mode="fixed" if options.focal_mode == "fixed" else "shared",
        )
        for e in expressions
    )
    cam_expr: list[int] = []
    cam_name: list[str] = []
    obs_cam, obs_pt, xy, prior = [], [], [], []
    pt_offset = [0]
    cx, cy, width, height = [], [], [], []
    for e_index, problem in enumerate(problems):
        first_cam, first_pt = len(cam_name), pt_offset[-1]
        cam_expr += [e_index] * problem.n_cameras
        cam_name += list(problem.image_names)
        obs_cam.append(problem.obs_cam + first_cam)
        obs_pt.append(problem.obs_pt + first_pt)
        xy.append(problem.centred_xy())
        prior.append(problem.initial_points)
        pt_offset.append(first_pt + problem.n_points)
        cx.append(problem.cx)
        cy.append(problem.cy)
        width.append(problem.width)
        height.append(problem.height)
    if options.focal_mode == "fixed":
        known = options.known_focal_px or {}
        missing = sorted({n for n in cam_name if n not in known})
        if missing:
            raise InputError(f"known_focal_px: no focal length for camera(s) {missing}")
        groups: tuple[str, ...] = ()
        cam_group = np.full(len(cam_name), -1, dtype=np.int64)
    elif options.focal_mode == "shared":
        groups = ("all",)
        cam_group = np.zeros(len(cam_name), dtype=np.int64)
    else:
        groups = tuple(dict.fromkeys(cam_name))
        cam_group = np.array([groups.index(n) for n in cam_name], dtype=np.int64)
    views = tuple(dict.fromkeys(cam_name))
    return _Layout(
        expressions=expressions,
        problems=problems,
        cam_expr=np.array(cam_expr, dtype=np.int64),
        cam_name=tuple(cam_name),
        cam_group=cam_group,
        groups=groups,
        cam_view=np.array([views.index(n) for n in cam_name], dtype=np.int64),
        views=views,
        obs_cam=np.concatenate(obs_cam),
        obs_pt=np.concatenate(obs_pt),
        xy=np.concatenate(xy),
        prior=np.concatenate(prior),
        pt_offset=np.array(pt_offset, dtype=np.int64),
        cx=np.concatenate(cx),
        cy=np.concatenate(cy),
        width=np.concatenate(width),
        height=np.concatenate(height),
    )


def _mean_rotation(rotations: list[F64]) -> F64:
    """The chordal L2 mean of rotations: the rotation nearest their sum (Hartley et al. 2013)."""
    U, _, Vt = np.linalg.svd(np.sum(rotations, axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    out: F64 = U @ D @ Vt
    return out


class _Model:
    """Residuals of the stacked session problem and their sparsity pattern.

    Unknowns, in order: the pose blocks (6 each: a rotation vector ``omega`` applied on the left
    of the starting rotation, and a translation), the log focal lengths (one per group), the
    points (3 each). ``"same-intrinsics"``: one pose block per photograph. ``"fixed-rig"``: one
    per expression (template frame -> reference camera), then one per non-reference camera name
    (reference camera -> that camera). Residuals: the pixel residuals (u, v per mark), the shape
    prior (3 per point), the EXIF prior (one per photograph with one).
    """

    def __init__(
        self,
        lay: _Layout,
        cameras: Mapping[str, Mapping[str, Camera]],
        points: Mapping[str, Mapping[int, F64]],
        options: SessionPoseOptions,
    ) -> None:
        self.lay, self.options = lay, options
        C, E = len(lay.cam_name), len(lay.expressions)
        R_start = np.empty((C, 3, 3))
        t_start = np.empty((C, 3))
        f_start = np.empty(C)
        for k, (e, name) in enumerate(zip(lay.cam_expr, lay.cam_name, strict=True)):
            cam = cameras[lay.expressions[e]][name]
            R_start[k], t_start[k], f_start[k] = cam.R, cam.t, cam.f
        if options.focal_mode == "fixed":
            known = options.known_focal_px or {}
            self.f_fixed = np.array([known[n] for n in lay.cam_name], dtype=np.float64)
            self.logf0 = np.zeros(0)
        else:
            self.f_fixed = np.zeros(0)
            self.logf0 = np.array(
                [np.mean(np.log(f_start[lay.cam_group == g])) for g in range(len(lay.groups))]
            )
        f_target = self.f_fixed if not len(self.logf0) else np.exp(self.logf0)[lay.cam_group]
        # Each camera starts at the session's focal length, moved along its axis so that the
        # face keeps its size in the image (the paper's s = f / t_z unchanged): started at its
        # own distance, a camera whose focal length changed would be tens of pixels off.
        t_start[:, 2] *= f_target / f_start
        self.rig = options.camera_model == "fixed-rig"
        # The rig's reference camera (used with "fixed-rig" only): the one in most expressions.
        self.reference: str = Counter(lay.cam_name).most_common(1)[0][0]
        if self.rig:
            self._init_rig(R_start, t_start)
            self.n_pose = E + len(lay.views)  # the reference camera's block stays at zero
        else:
            self.R0 = R_start
            self.t0 = t_start
            self.n_pose = C
        self.n_focal = len(self.logf0)
        stacked = []
        for e_index, e in enumerate(lay.expressions):
            pts = points[e]
            problem = lay.problems[e_index]
            stacked.append(
                np.array(
                    [
                        pts[int(v)] if int(v) in pts else problem.initial_points[j]
                        for j, v in enumerate(problem.vertex_ids)
                    ]
                )
            )
        self.points0 = np.concatenate(stacked).reshape(-1, 3)
        self.P = len(self.points0)
        self.M = len(lay.obs_cam)
        self.n = 6 * self.n_pose + self.n_focal + 3 * self.P
        self.sigma = options.shape_sigma
        exif = options.exif_focal_px or {}
        prior = [
            exif.get(lay.expressions[e], {}).get(n, np.nan)
            for e, n in zip(lay.cam_expr, lay.cam_name, strict=True)
        ]
        self.exif = np.array(prior, dtype=np.float64)
        self.exif_cams = (
            np.nonzero(np.isfinite(self.exif))[0] if self.n_focal else np.zeros(0, dtype=np.int64)
        )
        self.n_res = 2 * self.M + 3 * self.P + len(self.exif_cams)
        self.pattern = self.sparsity()  # fixed: every Jacobian fills it in

    def _init_rig(self, R_start: F64, t_start: F64) -> None:
        """Start the rig from the per-expression solutions: each camera's pose relative to the
        reference camera averaged over the expressions that have both."""
        lay, ref = self.lay, self.reference
        E = len(lay.expressions)
        by_expr: list[dict[str, int]] = [{} for _ in range(E)]
        for k, (e, name) in enumerate(zip(lay.cam_expr, lay.cam_name, strict=True)):
            by_expr[e][name] = k
        R_rel = np.empty((len(lay.views), 3, 3))
        t_rel = np.empty((len(lay.views), 3))
        for v_index, view in enumerate(lay.views):
            pairs = [(d[view], d[ref]) for d in by_expr if view in d and ref in d]
            if not pairs:
                raise InsufficientDataError(
                    f"fixed-rig: camera {view!r} is never photographed in the same expression as the "
                    f"reference camera {ref!r}, so its place in the rig is unknown"
                )
            Rs = [R_start[a] @ R_start[b].T for a, b in pairs]
            R_rel[v_index] = _mean_rotation(Rs)
            t_rel[v_index] = np.mean([t_start[a] - R_rel[v_index] @ t_start[b] for a, b in pairs], axis=0)
        R_head = np.empty((E, 3, 3))
        t_head = np.empty((E, 3))
        for e in range(E):
            view = ref if ref in by_expr[e] else next(iter(by_expr[e]))
            k, v_index = by_expr[e][view], lay.views.index(view)
            R_head[e] = R_rel[v_index].T @ R_start[k]
            t_head[e] = R_rel[v_index].T @ (t_start[k] - t_rel[v_index])
        self.R0 = np.concatenate([R_head, R_rel])
        self.t0 = np.concatenate([t_head, t_rel])

    # -- unknowns -------------------------------------------------------------------------
    def x0(self) -> F64:
        x = np.zeros(self.n)
        poses = x[: 6 * self.n_pose].reshape(self.n_pose, 6)
        poses[:, 3:] = self.t0
        x[6 * self.n_pose : 6 * self.n_pose + self.n_focal] = self.logf0
        x[6 * self.n_pose + self.n_focal :] = self.points0.ravel()
        return x

    def unpack(self, x: F64) -> tuple[F64, F64, F64, F64]:
        """(C, 3, 3) rotations, (C, 3) translations, (C,) focal lengths, (P, 3) points."""
        poses = x[: 6 * self.n_pose].reshape(self.n_pose, 6)
        R_blocks = rodrigues(poses[:, :3]) @ self.R0
        t_blocks = poses[:, 3:]
        lay = self.lay
        if self.rig:
            E = len(lay.expressions)
            ref = lay.views.index(self.reference)
            R_view = R_blocks[E:].copy()
            t_view = t_blocks[E:].copy()
            R_view[ref], t_view[ref] = np.eye(3), np.zeros(3)
            Rv, tv = R_view[lay.cam_view], t_view[lay.cam_view]
            Rh, th = R_blocks[lay.cam_expr], t_blocks[lay.cam_expr]
            R = Rv @ Rh
            t = np.einsum("kij,kj->ki", Rv, th) + tv
        else:
            R, t = R_blocks, t_blocks
        start = 6 * self.n_pose
        focal = np.exp(x[start : start + self.n_focal])[lay.cam_group] if self.n_focal else self.f_fixed
        pts = x[start + self.n_focal :].reshape(self.P, 3)
        return R, t, focal, pts

    def residuals(self, x: F64) -> F64:
        R, t, focal, pts = self.unpack(x)
        c, i = self.lay.obs_cam, self.lay.obs_pt
        q = np.einsum("mij,mj->mi", R[c], pts[i]) + t[c]
        out = np.empty(self.n_res)
        # A point behind a camera would divide by a negative depth; the clamp keeps the residual
        # large and finite there, so the solver steps back rather than through the camera.
        z = np.maximum(q[:, 2], 1e-6)
        proj = focal[c][:, None] * q[:, :2] / z[:, None]
        out[: 2 * self.M] = (proj - self.lay.xy).ravel()
        end = 2 * self.M + 3 * self.P
        out[2 * self.M : end] = (pts - self.lay.prior).ravel() / self.sigma
        if len(self.exif_cams):
            k = self.exif_cams
            out[end:] = (np.log(focal[k]) - np.log(self.exif[k])) / self.options.focal_prior_sigma
        return out

    def jacobian(self, x: F64) -> scipy.sparse.csr_matrix:
        """The residuals' analytic Jacobian, in :meth:`sparsity`'s pattern."""
        lay, M = self.lay, self.M
        c, i = lay.obs_cam, lay.obs_pt
        R, t, focal, pts = self.unpack(x)
        poses = x[: 6 * self.n_pose].reshape(self.n_pose, 6)
        omega = poses[:, :3]
        R_blocks = rodrigues(omega) @ self.R0
        Jl = so3_left_jacobian(omega)
        q = np.einsum("mij,mj->mi", R[c], pts[i]) + t[c]
        z = np.maximum(q[:, 2], 1e-6)
        n = q[:, :2] / z[:, None]
        dn_dq = np.zeros((M, 2, 3))
        dn_dq[:, 0, 0] = dn_dq[:, 1, 1] = 1.0 / z
        dn_dq[:, :, 2] = -n / z[:, None]
        dproj_dq = focal[c][:, None, None] * dn_dq  # (M, 2, 3)
        blocks: list[F64] = []  # (M', 2, width) in the order of sparsity()'s pairs
        if self.rig:
            E = len(lay.expressions)
            view = lay.cam_view[c]
            ref = lay.views.index(self.reference)
            Rv = R_blocks[E:][view]
            Rv[view == ref] = np.eye(3)
            head = lay.cam_expr[c]
            Rh_p = np.einsum("mij,mj->mi", R_blocks[head], pts[i])
            # q = Rv (Rh p + th) + tv; d(Rh p)/d omega_h = -[Rh p]x J_l(omega_h).
            d_head_rot = dproj_dq @ Rv @ (-skew(Rh_p) @ Jl[head])
            d_head_t = dproj_dq @ Rv
            blocks.append(np.concatenate([d_head_rot, d_head_t], axis=2))
            moving = view != ref
            inner = Rh_p + poses[head, 3:]
            Rv_in = np.einsum("mij,mj->mi", Rv, inner)
            d_view_rot = dproj_dq[moving] @ (-skew(Rv_in[moving]) @ Jl[E + view[moving]])
            blocks.append(np.concatenate([d_view_rot, dproj_dq[moving]], axis=2))
        else:
            Rp = np.einsum("mij,mj->mi", R[c], pts[i])
            d_rot = dproj_dq @ (-skew(Rp) @ Jl[c])
            blocks.append(np.concatenate([d_rot, dproj_dq], axis=2))
        if self.n_focal:
            blocks.append((focal[c][:, None] * n)[:, :, None])  # d / d log f
        blocks.append(dproj_dq @ R[c])
        # sparsity() lists each block's columns for its marks' u rows, then the same for v.
        u_vals = np.concatenate([b[:, 0, :].ravel() for b in blocks])
        v_vals = np.concatenate([b[:, 1, :].ravel() for b in blocks])
        vals = [u_vals, v_vals, np.full(3 * self.P, 1.0 / self.sigma)]
        if len(self.exif_cams):
            vals.append(np.full(len(self.exif_cams), 1.0 / self.options.focal_prior_sigma))
        pattern = self.pattern
        return scipy.sparse.csr_matrix(
            (np.concatenate(vals), (pattern.row, pattern.col)), shape=pattern.shape
        )

    def sparsity(self) -> scipy.sparse.coo_matrix:
        lay, M = self.lay, self.M
        c, i = lay.obs_cam, lay.obs_pt
        mark_rows = np.arange(M)
        pairs: list[tuple[I64, I64]] = []  # (mark index, column) of each dependence

        def block(marks: I64, first_col: I64, size: int) -> None:
            pairs.append((np.repeat(marks, size), (first_col[:, None] + np.arange(size)).ravel()))

        if self.rig:
            E = len(lay.expressions)
            block(mark_rows, 6 * lay.cam_expr[c], 6)
            view = lay.cam_view[c]
            moving = view != lay.views.index(self.reference)
            block(mark_rows[moving], 6 * (E + view[moving]), 6)
        else:
            block(mark_rows, 6 * c, 6)
        if self.n_focal:
            block(mark_rows, 6 * self.n_pose + lay.cam_group[c], 1)
        block(mark_rows, 6 * self.n_pose + self.n_focal + 3 * i, 3)
        marks = np.concatenate([m for m, _ in pairs])
        mark_cols = np.concatenate([col for _, col in pairs])
        rows = [2 * marks, 2 * marks + 1, 2 * M + np.arange(3 * self.P)]
        cols = [mark_cols, mark_cols, 6 * self.n_pose + self.n_focal + np.arange(3 * self.P)]
        if len(self.exif_cams):
            rows.append(2 * M + 3 * self.P + np.arange(len(self.exif_cams)))
            cols.append(6 * self.n_pose + lay.cam_group[self.exif_cams])
        r, cc = np.concatenate(rows), np.concatenate(cols)
        return scipy.sparse.coo_matrix((np.ones(len(r)), (r, cc)), shape=(self.n_res, self.n))


def recover_session_pose(
    starts: Mapping[str, PhotoPoseResult],
    template: Template,
    options: SessionPoseOptions | None = None,
) -> SessionPoseResult:
    """Refine every expression's cameras jointly under one session camera model.

    Args:
        starts: expression -> its own solution (:func:`facesynth.pose.recover_photo_pose`),
            which starts the joint one; its ``annotations`` (outliers already dropped) are the
            marks solved from. Photographs are matched across expressions by camera name.
        template: the generic head (the shape prior's positions).
        options: see :class:`SessionPoseOptions`.

    Returns:
        A :class:`SessionPoseResult`; ``failure`` says when it is not to be trusted (a mark
        behind its camera, or a photograph reprojecting worse than :data:`MAX_RMS_PX`), and it
        never holds NaN cameras.

    Raises:
        InsufficientDataError: no expression, or (fixed rig) a camera never photographed with
            the reference camera.
        InputError: bad options or annotations (as :func:`facesynth.pose.build_problem`).
    """
    opts = SessionPoseOptions() if options is None else options
    if not starts:
        raise InsufficientDataError("starts: a session pose needs at least one expression's solution")
    lay = _layout(starts, template, opts)
    cameras = {e: s.pose.cameras for e, s in starts.items()}
    points = {e: s.pose.points for e, s in starts.items()}
    if opts.camera_model == "fixed-rig":
        # The expressions' own solutions disagree on the focal length, hence on the distance
        # and the rig's baseline in template units; averaged as they are, the rig would start
        # tens of pixels off. Shared intrinsics first put every expression on one scale.
        first = _solve(_Model(lay, cameras, points, replace(opts, camera_model="same-intrinsics")))
        cameras, points = first.cameras, first.points
    result = _solve(_Model(lay, cameras, points, opts))
    alone = {e: float(s.pose.rms_px) for e, s in starts.items()}
    return replace(result, start_rms_px=alone, failure=result.failure or _misfit(result, alone))


def _misfit(result: SessionPoseResult, alone: Mapping[str, float]) -> PoseFailure | None:
    """A ``poor_fit`` failure for the expression the session's model explains far worse than
    its own cameras do (the model is wrong for it: other cameras, a moved rig, swapped names)."""
    worst, worst_ratio = None, 1.0
    for e, rms in result.expression_rms_px.items():
        limit = max(MISFIT_FACTOR * alone[e], alone[e] + MISFIT_MIN_PX)
        if rms > limit and rms / limit > worst_ratio:
            worst, worst_ratio = e, rms / limit
    if worst is None:
        return None
    return PoseFailure(
        "poor_fit",
        f"expression {worst!r} reprojects at {result.expression_rms_px[worst]:.2f} px RMS under the "
        f"session's camera model {result.camera_model!r}, against {alone[worst]:.2f} px with its own "
        "cameras: were its photographs really taken with the same cameras (and names)?",
        worst,
    )


def _solve(model: _Model) -> SessionPoseResult:
    opts = model.options
    dense = model.n <= DENSE_LIMIT

    def jac(x: F64) -> F64 | scipy.sparse.csr_matrix:
        J = model.jacobian(x)
        return J.toarray() if dense else J

    def run(x0: F64, loss: RobustLoss) -> Any:
        return least_squares(
            model.residuals,
            x0,
            jac=jac,
            method="trf",
            tr_solver="exact" if dense else "lsmr",
            tr_options={} if dense else {"atol": 1e-12, "btol": 1e-12},
            x_scale="jac",
            loss=loss,
            f_scale=opts.loss_scale_px,
            ftol=1e-8,
            xtol=1e-8,
            gtol=1e-12,
            max_nfev=opts.max_evaluations,
        )

    # Least squares first, then the robust loss from there: started tens of pixels off (the
    # expressions' own solutions disagree), the robust loss alone treats every mark as an
    # outlier and stalls (measured: 38 px RMS left on two UTwente expressions). The marks were
    # already cleaned of outliers by each expression's own solve.
    result = run(model.x0(), "linear")
    if opts.loss != "linear" and np.all(np.isfinite(result.x)):
        result = run(result.x, opts.loss)
    x = result.x if np.all(np.isfinite(result.x)) else model.x0()
    return _result(model, x, bool(result.status > 0), str(result.message))


def _result(model: _Model, x: F64, converged: bool, message: str) -> SessionPoseResult:
    lay, opts = model.lay, model.options
    R, t, focal, pts = model.unpack(x)
    c, i = lay.obs_cam, lay.obs_pt
    q = np.einsum("mij,mj->mi", R[c], pts[i]) + t[c]
    failure = None
    if np.any(q[:, 2] <= 0):
        k = int(c[np.argmin(q[:, 2])])
        where = f"{lay.expressions[lay.cam_expr[k]]}/{lay.cam_name[k]}"
        failure = PoseFailure("behind_camera", f"marked points end up behind camera {where}", where)
    res = model.residuals(x)[: 2 * model.M].reshape(-1, 2)
    sq = np.sum(res * res, axis=1)
    cameras: dict[str, dict[str, Camera]] = {e: {} for e in lay.expressions}
    points: dict[str, dict[int, F64]] = {}
    expression_rms: dict[str, float] = {}
    for e_index, e in enumerate(lay.expressions):
        lo = lay.pt_offset[e_index]
        vertex_ids = lay.problems[e_index].vertex_ids
        points[e] = {int(v): pts[lo + j].copy() for j, v in enumerate(vertex_ids)}
        expression_rms[e] = float(np.sqrt(np.mean(sq[lay.cam_expr[c] == e_index])))
    for k, (e_index, name) in enumerate(zip(lay.cam_expr, lay.cam_name, strict=True)):
        cameras[lay.expressions[e_index]][name] = Camera(
            R=R[k],
            t=t[k],
            f=float(focal[k]),
            cx=float(lay.cx[k]),
            cy=float(lay.cy[k]),
            width=int(lay.width[k]),
            height=int(lay.height[k]),
        )
        cam_rms = float(np.sqrt(np.mean(sq[c == k])))
        if failure is None and cam_rms > MAX_RMS_PX:
            where = f"{lay.expressions[e_index]}/{name}"
            failure = PoseFailure(
                "poor_fit",
                f"photograph {where} reprojects at {cam_rms:.1f} px RMS under the session's camera model "
                f"{opts.camera_model!r}: were the expressions really taken with the same cameras?",
                where,
            )
    focal_px = {g: float(focal[lay.cam_group == gi][0]) for gi, g in enumerate(lay.groups)}
    if not lay.groups:
        focal_px = {n: float(f) for n, f in (opts.known_focal_px or {}).items() if n in lay.cam_name}
    rig: dict[str, RigCamera] = {}
    if model.rig:
        poses = x[: 6 * model.n_pose].reshape(model.n_pose, 6)
        E = len(lay.expressions)
        R_blocks = rodrigues(poses[:, :3]) @ model.R0
        for v_index, view in enumerate(lay.views):
            if view == model.reference:
                rig[view] = RigCamera(np.eye(3), np.zeros(3))
            else:
                rig[view] = RigCamera(R_blocks[E + v_index].copy(), poses[E + v_index, 3:].copy())
    return SessionPoseResult(
        cameras=cameras,
        points=points,
        rms_px=float(np.sqrt(np.mean(sq))),
        expression_rms_px=expression_rms,
        start_rms_px={},
        focal_px=focal_px,
        camera_model=opts.camera_model,
        focal_mode=opts.focal_mode,
        converged=converged,
        message=message,
        rig=rig,
        reference=model.reference if model.rig else None,
        failure=failure,
    )
