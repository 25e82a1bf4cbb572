"""``facesynth pose``: cameras and 3D feature points from marked photographs (§2.1)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping
from typing import get_args

import numpy as np

from facesynth.annotations import Annotations, load_annotations
from facesynth.camera_file import load_cameras, save_cameras
from facesynth.cli.common import Subcommands
from facesynth.errors import InputError
from facesynth.pose import PoseResult, recover_pose
from facesynth.pose.bundle import RobustLoss
from facesynth.pose.problem import FOCAL_MODES
from facesynth.pose.resection import view_hint

__all__ = ["register_pose"]


def _camera_lines(result: PoseResult) -> list[str]:
    """One line per camera: focal length, direction and distance from the points' centre, RMS."""
    centre = np.mean(list(result.points.values()), axis=0)
    lines = []
    for name, cam in result.cameras.items():
        az, el = view_hint(cam, centre)
        dist = float(np.linalg.norm(cam.centre - centre))
        lines.append(
            f"{name:>12}  f={cam.f:8.1f} px  azimuth={az:7.2f}°  elevation={el:6.2f}°  "
            f"distance={dist:7.2f}  rms={result.camera_rms_px[name]:.3f} px"
        )
    return lines


def _report(result: PoseResult, solver: str, seconds: float, **extra: object) -> str:
    """The ``--json`` document: per camera its focal length, view direction, distance and RMS."""
    centre = np.mean(list(result.points.values()), axis=0)
    cameras = {}
    for name, cam in result.cameras.items():
        az, el = view_hint(cam, centre)
        cameras[name] = {
            "f_px": round(float(cam.f), 3),
            "azimuth_deg": round(float(az), 3),
            "elevation_deg": round(float(el), 3),
            "distance": round(float(np.linalg.norm(cam.centre - centre)), 4),
            "rms_px": round(float(result.camera_rms_px[name]), 4),
        }
    doc = {
        "format": "facesynth/pose-report@1",
        "solver": solver,
        "rms_px": round(float(result.rms_px), 4),
        "points": len(result.points),
        "cameras": cameras,
        "seconds": round(seconds, 3),
        **extra,
    }
    return json.dumps(doc, indent=1)


def _cmd_pose(args: argparse.Namespace) -> int:
    annotations = load_annotations(args.annotations)
    known = None
    if args.intrinsics:
        known = {n: c.f for n, c in load_cameras(args.intrinsics).cameras.items() if n in annotations.images}
    if args.photos:
        return _pose_photos(args, annotations, known)
    start = time.perf_counter()
    result = recover_pose(
        annotations,
        method=args.method,
        focal_mode=args.focal_mode,
        known_focal_px=known,
        loss=args.loss,
        loss_scale_px=args.loss_scale,
        estimate_k1=args.estimate_k1,
    )
    elapsed = time.perf_counter() - start
    if not result.ok:
        assert result.failure is not None
        print(
            f"facesynth pose: failed ({result.failure.reason}): {result.failure.message}",
            file=sys.stderr,
        )
        return 2
    save_cameras(args.output, result.to_camera_set())
    if args.json:
        print(
            _report(
                result,
                args.method,
                elapsed,
                focal=args.focal_mode,
                iterations=result.iterations,
                k1=result.k1,
            )
        )
        return 0
    for line in _camera_lines(result):
        print(line)
    print(
        f"RMS reprojection error {result.rms_px:.3f} px over {len(result.cameras)} images and "
        f"{len(result.points)} points ({args.method}, focal {args.focal_mode}, {result.iterations} "
        f"iterations, {elapsed * 1e3:.0f} ms)"
    )
    if args.estimate_k1:
        print(
            f"radial distortion k1 = {result.k1:+.4f} (the cameras are pinholes for marks undistorted by it)"
        )
    return 0


def _pose_photos(
    args: argparse.Namespace, annotations: Annotations, known: Mapping[str, float] | None
) -> int:
    """``--photos``: the solver ``facesynth build`` uses (:func:`facesynth.pose.recover_photo_pose`),
    prepared as the build prepares it (:meth:`facesynth.pose.PhotoPoseOptions.for_photos`)."""
    from facesynth.pose import PhotoPoseOptions, recover_photo_pose
    from facesynth.template import load_template

    ignored = [
        flag
        for flag, given in (
            ("--method", args.method != "lm"),
            ("--loss", args.loss != "linear"),
            ("--loss-scale", args.loss_scale != 1.0),
            ("--estimate-k1", args.estimate_k1),
        )
        if given
    ]
    if ignored:
        raise InputError(
            f"--photos: {', '.join(ignored)} do not apply (the photo solver has its own robust loss)"
        )
    photos = {n: annotations.image_path(n) for n in annotations.images}
    options = PhotoPoseOptions.for_photos(args.focal_mode, known, photos)
    template = load_template()
    start = time.perf_counter()
    solved = recover_photo_pose(annotations, template, options)
    elapsed = time.perf_counter() - start
    result = solved.pose
    if args.json:
        save_cameras(args.output, solved.to_camera_set())
        print(
            _report(
                result,
                "photos",
                elapsed,
                focal=options.focal_mode,
                start=solved.start,
                outliers_dropped=solved.dropped,
                focal_std_px={v: round(x, 1) for v, x in solved.focal_std_px.items()},
            )
        )
        return 0
    for line in _camera_lines(result):
        print(line)
    print(
        f"RMS reprojection error {result.rms_px:.3f} px over {len(result.cameras)} images and "
        f"{len(result.points)} points (photos, focal {options.focal_mode}, start: {solved.start}, "
        f"{solved.dropped} outlier mark(s) dropped, {elapsed * 1e3:.0f} ms)"
    )
    save_cameras(args.output, solved.to_camera_set())
    return 0


def register_pose(sub: Subcommands) -> None:
    pose = sub.add_parser("pose", help="recover cameras and 3D feature points from marked photographs (§2.1)")
    pose.add_argument("annotations", help="facesynth/annotations@1 file")
    pose.add_argument("-o", "--output", required=True, help="facesynth/cameras@1 file to write")
    pose.add_argument("--json", action="store_true", help="print one JSON report instead of the lines")
    pose.add_argument(
        "--method",
        choices=["paper", "lm"],
        default="lm",
        help="paper: §2.1 alone; lm: then bundle adjustment (default)",
    )
    pose.add_argument(
        "--focal-mode",
        choices=list(FOCAL_MODES),
        default="per-camera",
        help="focal lengths: one unknown per image (default), one shared unknown, or known",
    )
    pose.add_argument(
        "--intrinsics",
        help="cameras@1 file whose focal lengths are the known ones (with --focal-mode fixed)",
    )
    pose.add_argument(
        "--estimate-k1",
        action="store_true",
        help="also estimate one radial distortion coefficient k1 for all photographs (with --method lm)",
    )
    pose.add_argument(
        "--loss",
        choices=list(get_args(RobustLoss)),
        default="linear",
        help="robust loss of the bundle adjustment",
    )
    pose.add_argument(
        "--loss-scale",
        type=float,
        default=1.0,
        help="pixels beyond which the robust loss down-weights (default 1)",
    )
    pose.add_argument(
        "--photos",
        action="store_true",
        help="the solver for real photographs: several starts, robust loss, shape prior, EXIF focal "
        "lengths, outlier marks dropped (the one `facesynth build` uses)",
    )
    pose.set_defaults(func=_cmd_pose)
