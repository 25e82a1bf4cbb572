"""Pose recovery for real photographs: several starts, robust loss, shape prior, outliers.

The paper's solver (§2.1) assumes hand-placed marks and rough hand-given view directions. On
photographs with detected landmarks (or hand marks without hints) three things go wrong that
this solver guards against: the iteration, started far off, settles in a wrong basin (a face
10 cm from the lens); narrowly spaced views leave the focal lengths and the depth of the face
weakly determined; and a few marks are plainly wrong. So :func:`recover_photo_pose` starts
:func:`facesynth.pose.recover_pose` from the view hints and from each photograph's resection
against the template at a few focal lengths, keeps the start reprojecting best under a Huber
loss, holds the points near the template's shape, uses EXIF focal lengths as a prior, drops the
marks reprojecting far worse than the rest and solves once more from the first solution.

Used by the pose stage of ``facesynth build`` and by ``facesynth pose --photos``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError, InsufficientDataError
from facesynth.images import exif_focal_px
from facesynth.pose.bundle import RobustLoss
from facesynth.pose.init import DEFAULT_FOCAL_FACTOR, START_FOCAL_FACTORS
from facesynth.pose.problem import FOCAL_MODES, FocalMode
from facesynth.pose.recover import recover_pose
from facesynth.pose.resection import resect_camera, resect_cameras, view_hint
from facesynth.pose.result import PoseResult
from facesynth.template import IBUG_POSE, Template, load_template
from facesynth.typing import F64

__all__ = [
    "OutlierDrop",
    "PhotoPoseOptions",
    "PhotoPoseResult",
    "drop_outliers",
    "hint_from_landmarks",
    "recover_photo_pose",
]

# Marks reprojecting worse than max(OUTLIER_MIN_PX, OUTLIER_MEDIAN_FACTOR x the median
# residual) after the first pose recovery are dropped before the second (for Gaussian noise the
# median 2D residual is about 1.18 sigma, so the factor 3 cuts at about 3.5 sigma).
OUTLIER_MIN_PX = 3.0
OUTLIER_MEDIAN_FACTOR = 3.0
# The bundle adjustment holds each point within about this distance (cm) of the template
# (:func:`facesynth.pose.bundle.bundle_adjust`'s ``shape_sigma``): narrowly spaced views and
# detected landmarks leave the depth of the face trading off against the angles between the
# views. Measured on the UTwente rig (benchmarks/accuracy_rig.py): worst relative-rotation error
# over five expressions 3.97 deg without it, 1.82 deg at 0.5 cm (focal lengths unknown); with
# known focal lengths the depth is better determined and 1.0 cm is best (1.67 deg).
SHAPE_SIGMA_CM = 0.5
SHAPE_SIGMA_KNOWN_FOCAL_CM = 1.0
# The Huber loss's scale (pixels): a stray mark a few pixels off must not decide the pose (also
# :func:`facesynth.pose.locate.locate_camera`'s, which places a new photograph by its landmarks).
HUBER_PX = 2.0
# Detected landmarks err by several pixels; a start is rejected only when it reprojects far worse.
MAX_RMS_PX = 20.0


@dataclass(frozen=True)
class PhotoPoseOptions:
    """How :func:`recover_photo_pose` solves (the defaults are those of ``facesynth build``).

    Attributes:
        focal_mode: as :func:`facesynth.pose.recover_pose`'s (``"fixed"`` with
            ``known_focal_px``).
        known_focal_px: image name -> known focal length in pixels (a calibration), or None.
        exif_focal_px: image name -> focal length from the photograph's EXIF, in pixels; a prior
            (about 10 %) and, when every image has one, one more start. Ignored when known.
        loss, loss_scale_px: the bundle adjustment's robust loss and its scale in pixels.
        max_rms_px: a start reprojecting worse than this is rejected (``poor_fit``).
        shape_sigma_cm: how far (cm) the points may stray from the template's shape, focal
            lengths unknown; ``shape_sigma_known_focal_cm`` with known ones.
        start_focal_factors: focal lengths, in units of each image's longer side, the
            resection starts are made at when the focal lengths are unknown.
        outlier_min_px, outlier_median_factor: marks reprojecting worse than
            ``max(outlier_min_px, outlier_median_factor x median residual)`` after the first
            solve are dropped before the second.
    """

    focal_mode: FocalMode = "per-camera"
    known_focal_px: Mapping[str, float] | None = None
    exif_focal_px: Mapping[str, float] | None = None
    loss: RobustLoss = "huber"
    loss_scale_px: float = HUBER_PX
    max_rms_px: float = MAX_RMS_PX
    shape_sigma_cm: float = SHAPE_SIGMA_CM
    shape_sigma_known_focal_cm: float = SHAPE_SIGMA_KNOWN_FOCAL_CM
    start_focal_factors: tuple[float, ...] = START_FOCAL_FACTORS
    outlier_min_px: float = OUTLIER_MIN_PX
    outlier_median_factor: float = OUTLIER_MEDIAN_FACTOR

    def __post_init__(self) -> None:
        if self.focal_mode not in FOCAL_MODES:
            raise InputError(f"focal_mode: expected one of {FOCAL_MODES}, got {self.focal_mode!r}")
        for name in (
            "loss_scale_px",
            "max_rms_px",
            "shape_sigma_cm",
            "shape_sigma_known_focal_cm",
            "outlier_min_px",
            "outlier_median_factor",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a positive number, got {value!r}")
        if not self.start_focal_factors or not all(
            np.isfinite(k) and k > 0 for k in self.start_focal_factors
        ):
            raise InputError(
                f"start_focal_factors: expected positive numbers, got {self.start_focal_factors!r}"
            )

    @classmethod
    def for_photos(
        cls,
        focal_mode: FocalMode,
        known_focal_px: Mapping[str, float] | None,
        photos: Mapping[str, str | os.PathLike[str] | None],
    ) -> PhotoPoseOptions:
        """The options ``facesynth build`` and ``facesynth pose --photos`` solve with.

        Known focal lengths (a calibration) are held fixed (``focal_mode`` ``"fixed"``; no
        EXIF is read). Otherwise ``focal_mode`` and, as a prior, the EXIF focal lengths of the
        ``photos`` (image name -> the photograph's file) that exist and have one.
        """
        if known_focal_px is not None:
            return cls(focal_mode="fixed", known_focal_px=known_focal_px)
        found = {
            name: exif_focal_px(path)
            for name, path in photos.items()
            if path is not None and Path(path).is_file()
        }
        exif = {name: f for name, f in found.items() if f is not None}
        return cls(focal_mode=focal_mode, exif_focal_px=exif or None)


@dataclass(frozen=True, eq=False)
class PhotoPoseResult:
    """What :func:`recover_photo_pose` found.

    Attributes:
        pose: the final solution (after outliers were dropped, when that solve succeeded).
        start: which start the first solve kept, e.g. ``"resection, f = 2.5 x image size"``
            (the second solve starts from the first's solution).
        dropped: the number of marks (one per image a point was marked in) dropped as
            outliers; 0 when none were or the second solve was not kept.
        first: the first solution, before any marks were dropped.
        annotations: the marks ``pose`` was solved from (``first``'s less the outliers).
        focal_known: the focal lengths were given (``known_focal_px``), not solved for.
    """

    pose: PoseResult
    start: str
    dropped: int
    first: PoseResult
    annotations: Annotations
    focal_known: bool = False

    @property
    def focal_std_px(self) -> dict[str, float]:
        """Image name -> standard deviation of its solved focal length in pixels, from the marks'
        scatter (first order; finite ones only); empty when the focal lengths were known."""
        if self.focal_known:
            return {}
        return {v: float(x) for v, x in self.pose.focal_std_px.items() if np.isfinite(x)}

    def to_camera_set(self) -> CameraSet:
        """``pose``'s cameras, with :attr:`focal_std_px` as ``extra["focal_std_px"]`` when any."""
        cams = self.pose.to_camera_set()
        std = self.focal_std_px
        if std:
            cams = replace(cams, extra={**cams.extra, "focal_std_px": std})
        return cams


@dataclass(frozen=True)
class OutlierDrop:
    """What :func:`drop_outliers` kept.

    Attributes:
        annotations: the annotations less the outlying marks (a point left with fewer than two
            marks goes altogether).
        dropped: how many marks were removed.
        limit_px: the reprojection error above which a mark was an outlier (inf when no mark
            could be checked).
    """

    annotations: Annotations
    dropped: int
    limit_px: float


def hint_from_landmarks(
    points68: F64, template: Template, width: int, height: int, focal_px: float | None = None
) -> tuple[float, float]:
    """(azimuth_deg, elevation_deg) of a photograph's camera from its 68 landmarks alone.

    ``points68``: (68, 2) float64 pixels in iBUG order (NaN for points left out). A resection
    against the template (:func:`facesynth.pose.resection.resect_camera`) with the principal
    point at the image centre and ``focal_px`` (default :data:`DEFAULT_FOCAL_FACTOR` x the
    longer side); the paper's solver only needs the rough direction (§2.1 starts from such a
    guess). (0, 0) when the resection fails.
    """
    ids = np.array(IBUG_POSE)
    pts = np.asarray(points68, dtype=np.float64)
    ids = ids[np.all(np.isfinite(pts[ids]), axis=1)]  # points left out by matching are NaN
    obj = template.vertices[template.landmarks68[ids]].astype(np.float64)
    f = DEFAULT_FOCAL_FACTOR * max(width, height) if focal_px is None else focal_px
    try:
        camera = resect_camera(obj, pts[ids], f, width, height)
    except InsufficientDataError:
        return 0.0, 0.0
    return view_hint(camera, obj.mean(axis=0))


def recover_photo_pose(
    annotations: Annotations,
    template: Template | None = None,
    options: PhotoPoseOptions | None = None,
) -> PhotoPoseResult:
    """Pose recovery (§2.1 + bundle adjustment) for photographs, outlying marks dropped.

    The best solution over several starts (:func:`facesynth.pose.recover_pose`); then the
    marks reprojecting far worse than the rest are dropped (:func:`drop_outliers`) and the pose
    is recovered again from the first solution (and the other starts), kept if it succeeds.

    Args:
        annotations: the marked photographs; only points with ``use="pose"`` take part.
        template: the generic head (default: ICT-FaceKit from the data root).
        options: see :class:`PhotoPoseOptions` (default: its defaults).

    Raises:
        InsufficientDataError: pose recovery failed from every start.
        InputError (and subclasses): bad arguments or annotations, as ``recover_pose``.
    """
    tmpl = load_template() if template is None else template
    opts = PhotoPoseOptions() if options is None else options
    first, start = _best_of_starts(annotations, tmpl, opts, None)
    drop = drop_outliers(
        annotations,
        first.cameras,
        first.points,
        min_px=opts.outlier_min_px,
        median_factor=opts.outlier_median_factor,
    )
    pose, used, dropped = first, annotations, drop.dropped
    if drop.dropped:
        second, _ = _best_of_starts(drop.annotations, tmpl, opts, dict(first.cameras))
        if second.ok:
            pose, used = second, drop.annotations
        else:
            dropped = 0
    return PhotoPoseResult(
        pose=pose,
        start=start,
        dropped=dropped,
        first=first,
        annotations=used,
        focal_known=opts.known_focal_px is not None,
    )


def _best_of_starts(
    ann: Annotations,
    template: Template,
    options: PhotoPoseOptions,
    first: Mapping[str, Camera] | None,
) -> tuple[PoseResult, str]:
    """The solution reprojecting best over the starts, and the start's label.

    Started from ``first`` (a previous solution) when given, the view hints, and each
    photograph's resection against the template at the known focal lengths, or the EXIF ones
    and a few guesses (a Huber loss keeps stray marks from deciding which is best).
    """
    known, exif = options.known_focal_px, options.exif_focal_px
    shape_sigma = options.shape_sigma_known_focal_cm if known else options.shape_sigma_cm
    side = {v: max(i.width, i.height) for v, i in ann.images.items()}
    starts: list[tuple[str, Mapping[str, Camera] | None]] = []
    if first is not None:
        starts.append(("previous solution", first))
    starts.append(("view hints", None))
    candidates: list[tuple[str, dict[str, float]]] = []
    if known:
        candidates.append(("resection", dict(known)))
    else:
        if exif and set(exif) == set(side):
            candidates.append(("resection, EXIF focal lengths", dict(exif)))
        candidates += [
            (f"resection, f = {k:g} x image size", {v: k * s for v, s in side.items()})
            for k in options.start_focal_factors
        ]
    for label, focal in candidates:
        try:
            starts.append((label, resect_cameras(ann, template.vertices, focal)))
        except InputError:
            continue
    best, best_label, failures = None, "", []
    weak = None  # a solution whose focal length only the template's shape determines
    for label, cams in starts:
        result = recover_pose(
            ann,
            template,
            start_cameras=cams,
            focal_mode=options.focal_mode,
            known_focal_px=known,
            loss=options.loss,
            loss_scale_px=options.loss_scale_px,
            max_rms_px=options.max_rms_px,
            shape_sigma=shape_sigma,
            focal_prior_px=dict(exif) if exif else None,
        )
        if result.failure is not None:
            failures.append(f"from {label}: {result.failure.reason} ({result.failure.message})")
            usable = result.failure.reason == "ill_conditioned" and bool(result.cameras)
            if usable and (weak is None or result.rms_px < weak[0].rms_px):
                weak = (result, label)
            continue
        if best is None or result.rms_px < best.rms_px - 1e-9:
            best, best_label = result, label
    if best is None and weak is not None:
        # Two views whose axes meet cannot fix a focal length (Hartley & Zisserman 2003, §19.4);
        # the shape prior still gives one, from the template's depth. Kept, and said.
        best = replace(weak[0], failure=None)
        best_label = f"{weak[1]}; the focal length is set by the template's shape, not the photographs"
    if best is None:
        raise InsufficientDataError("pose recovery failed from every start: " + "; ".join(failures))
    return best, best_label


def drop_outliers(
    annotations: Annotations,
    cameras: Mapping[str, Camera],
    points: Mapping[int, F64],
    *,
    min_px: float = OUTLIER_MIN_PX,
    median_factor: float = OUTLIER_MEDIAN_FACTOR,
) -> OutlierDrop:
    """The annotations less the ``pose`` marks reprojecting far worse than the rest.

    ``points``: template vertex id -> (3,) float64 position, seen through ``cameras`` (a pose
    solution). A mark goes when it reprojects worse than ``max(min_px, median_factor x the
    median residual)``; a point left with fewer than two marks goes altogether.
    """
    residuals = [
        float(np.linalg.norm(cameras[v].project(points[p.vertex][None])[0] - xy))
        for p in annotations.points
        if p.use == "pose" and p.vertex in points
        for v, xy in p.at.items()
    ]
    # A robust scale: a few stray marks must not raise the bar that is to catch them.
    limit = max(min_px, median_factor * float(np.median(residuals))) if residuals else np.inf
    kept, dropped = [], 0
    for p in annotations.points:
        if p.use != "pose" or p.vertex not in points:
            kept.append(p)
            continue
        at = {}
        for view, xy in p.at.items():
            err = float(np.linalg.norm(cameras[view].project(points[p.vertex][None])[0] - xy))
            if err <= limit:
                at[view] = xy
            else:
                dropped += 1
        if len(at) >= 2:
            kept.append(replace(p, at=at))
        else:
            dropped += len(at)
    return OutlierDrop(
        annotations=replace(annotations, points=tuple(kept)), dropped=dropped, limit_px=float(limit)
    )
