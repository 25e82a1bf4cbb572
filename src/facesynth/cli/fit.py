"""``facesynth fit``: the generic head fitted to the recovered points (§2.2, §2.3)."""

from __future__ import annotations

import argparse
import time

from facesynth.annotations import load_annotations
from facesynth.camera_file import load_cameras
from facesynth.cli.common import UNIT_NAMES, UNIT_SCALE, Subcommands, print_report, steps
from facesynth.errors import InputError

__all__ = ["register_fit"]


def _cmd_fit(args: argparse.Namespace) -> int:
    from facesynth.fit import (
        StereoRefineOptions,
        fit_annotations,
        refine_with_stereo,
        seat_inner_parts,
    )
    from facesynth.landmarks import load_grays
    from facesynth.meshio import write_obj
    from facesynth.template import load_template

    if args.stereo_points < 0:
        raise InputError(f"--stereo-points: expected a count >= 0, got {args.stereo_points}")
    if args.stereo_points and (args.kernel != "paper" or args.no_rigid):
        # The stereo refits (as the build's) use the paper's kernel with rigid eyes and teeth.
        raise InputError(
            "--stereo-points: refits with the paper kernel and rigid parts; drop --kernel/--no-rigid"
        )
    annotations = load_annotations(args.annotations)
    cameras = load_cameras(args.cameras)
    template = load_template()
    prior = () if args.prior == "none" else tuple(args.prior.split("+"))
    # The build's first fit has 2 refinements before its stereo rounds; without stereo the
    # command's default stays 1.
    refinements = args.refinements if args.refinements is not None else (2 if args.stereo_points else 1)
    start = time.perf_counter()
    stereo = bool(args.stereo_points) and len(annotations.images) >= 2
    stereo_points = 0
    with steps(3 if stereo else 2, "fit", enabled=not args.json) as step:
        step("marks")
        result = fit_annotations(
            annotations,
            cameras,
            template,
            kernel=args.kernel,
            smoothing=args.smoothing,
            rigid=not args.no_rigid,
            refinements=refinements,
            prior=prior,
        )
        stereo_note = ""
        if args.stereo_points and not stereo:
            stereo_note = " (no stereo: one photograph)"
        elif stereo:
            # §2.3 refinement with points found between the photographs, as Builder.fit does it.
            step("stereo")
            grays = load_grays(annotations, where=str(args.annotations))
            options = StereoRefineOptions(points=args.stereo_points, smoothing=args.smoothing, prior=prior)
            refined = refine_with_stereo(annotations, cameras, template, grays, result, options)
            result = refined.fit
            stereo_points = refined.stereo_points
            stereo_note = f" ({stereo_points} from stereo between the photographs)"
        step("write")
        vertices = result.vertices
        if not args.no_rigid:
            # As the build does: the teeth and the mouth's inside behind the lips, the lids
            # over the eyeballs.
            vertices = seat_inner_parts(template, vertices).vertices
        write_obj(
            args.output,
            template,
            vertices * UNIT_SCALE[args.units],
            comment=f"fitted to {args.annotations}\nunits: {UNIT_NAMES[args.units]}",
        )
    elapsed = time.perf_counter() - start
    if args.json:
        print_report(
            {
                "format": "facesynth/fit-report@1",
                "output": str(args.output),
                "units": args.units,
                "vertices": template.n_vertices,
                "constraints": len(result.targets),
                "stereo_points": stereo_points,
                "stages": [
                    {
                        "name": s.name,
                        "constraints": s.constraints,
                        "reprojection_rms_px": round(float(s.reprojection_rms_px), 4),
                        "triangulation_rms_px": round(float(s.triangulation_rms_px), 4),
                        "single_view": s.single_view,
                        "curve_points": s.curve_points,
                    }
                    for s in result.stages
                ],
                "seconds": round(elapsed, 3),
            }
        )
        return 0
    if args.report:
        for stage in result.stages:
            extra = ""
            if stage.triangulation_rms_px:
                extra = f", triangulation {stage.triangulation_rms_px:.3f} px"
            if stage.single_view:
                extra += f", {stage.single_view} single-view point(s)"
            print(
                f"{stage.name:>14}: {stage.constraints:4d} constraints, marks reproject at "
                f"{stage.reprojection_rms_px:.3f} px RMS{extra}"
            )
    print(
        f"wrote {args.output} ({template.n_vertices} vertices, {len(result.targets)} constraints"
        f"{stereo_note}, {elapsed * 1e3:.0f} ms)"
    )
    return 0


def register_fit(sub: Subcommands) -> None:
    fit = sub.add_parser("fit", help="fit the generic head to pose and refine points (§2.2, §2.3)")
    fit.add_argument("annotations", help="facesynth/annotations@1 file")
    fit.add_argument("--cameras", required=True, help="facesynth/cameras@1 file from `facesynth pose`")
    fit.add_argument("-o", "--output", required=True, help="OBJ file to write (template topology, UVs)")
    fit.add_argument(
        "--units",
        choices=sorted(UNIT_SCALE),
        default="cm",
        help="units of the OBJ (default cm, facesynth's own; m for Blender and game engines)",
    )
    fit.add_argument(
        "--kernel",
        choices=["paper", "thin_plate", "linear", "cubic", "gaussian"],
        default="paper",
        help="RBF kernel (default: the paper's exp(-r/64), §2.2)",
    )
    fit.add_argument(
        "--smoothing", type=float, default=0.0, help="RBF smoothing for noisy points (default 0)"
    )
    fit.add_argument(
        "--refinements",
        type=int,
        default=None,
        help="refinement rounds with the refine points (default 1; 2 with --stereo-points, as the build)",
    )
    fit.add_argument(
        "--prior",
        choices=["none", "identity", "identity+expression"],
        default="none",
        help="fit the template's shape modes first, then let the RBF absorb the rest (beyond the paper)",
    )
    fit.add_argument("--no-rigid", action="store_true", help="let eyeballs and teeth deform with the warp")
    fit.add_argument(
        "--stereo-points",
        type=int,
        default=0,
        metavar="N",
        help="model-based stereo (§2.3): refine with up to N points matched between the photographs, "
        "as facesynth build does (it uses 4000; default 0: off). Needs the annotations' image files",
    )
    fit.add_argument("--report", action="store_true", help="print per-stage residuals")
    fit.add_argument(
        "--json",
        action="store_true",
        help="print one JSON report (per-stage residuals, counts), not the lines",
    )
    fit.set_defaults(func=_cmd_fit)
