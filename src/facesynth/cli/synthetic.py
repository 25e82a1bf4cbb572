"""``facesynth synth | demo``: generated scenes with ground truth, and the demo against it.

The only module of the library that imports :mod:`facesynth.synth` (a leaf for tests and
benchmarks; ``tests/test_architecture.py`` checks it).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.annotations import Annotations, load_annotations
from facesynth.camera_file import CameraSet, load_cameras
from facesynth.cli.common import Subcommands
from facesynth.pose import compare_poses, recover_pose
from facesynth.pose.resection import view_hint

__all__ = ["register_demo", "register_synth"]


def _cmd_synth(args: argparse.Namespace) -> int:
    from facesynth.synth import make_scene, write_scene

    scene = make_scene(
        args.seed, n_cameras=args.views, landmarks=args.points, refine=args.refine, sigma_px=args.sigma
    )
    ann, truth = write_scene(scene, args.output)
    print(f"wrote {ann} and {truth}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from facesynth.synth import MILD_EXPRESSIONS, make_scene, write_scene

    scene = make_scene(
        args.seed,
        n_cameras=args.views,
        landmarks=args.points,
        refine="dense112",
        sigma_px=args.sigma,
        expression=MILD_EXPRESSIONS["smile"],
    )
    out = Path(args.output) if args.output else Path(tempfile.mkdtemp(prefix="facesynth-demo-"))
    ann_path, truth_path = write_scene(scene, out)
    annotations = load_annotations(ann_path)
    truth = load_cameras(truth_path)
    n_marks = sum(len(p.at) for p in annotations.points)
    print(
        f"Synthetic scene (seed {args.seed}): {len(annotations.images)} photographs of a random "
        f"smiling subject, {len(annotations.points_for('pose'))} pose points ({args.points}) and "
        f"{len(annotations.points_for('refine'))} refine points, {n_marks} marks with σ = "
        f"{args.sigma} px noise\n  files: {ann_path}, {truth_path}\n"
    )
    recover_pose(annotations, method="paper")  # warm the compiled kernels so timings are fair
    cameras: CameraSet | None = None
    for method in ("paper", "lm"):
        start = time.perf_counter()
        result = recover_pose(annotations, method=method)
        elapsed = time.perf_counter() - start
        title = "paper's method (§2.1)" if method == "paper" else "paper's method + bundle adjustment"
        if not result.ok:
            assert result.failure is not None
            print(f"{title}: failed: {result.failure.message}")
            continue
        cmp = compare_poses(
            result.cameras, result.points, truth.cameras, truth.points, result.multi_view_points()
        )
        print(f"{title}: RMS {result.rms_px:.3f} px, {result.iterations} iterations, {elapsed * 1e3:.1f} ms")
        print(
            f"  {'image':>8} {'f true':>8} {'f found':>8} {'f err':>7} {'rot err':>8} "
            f"{'hint':>12} {'found':>14}"
        )
        for name, cam in result.cameras.items():
            info = annotations.images[name]
            az, el = view_hint(cam, np.mean(list(result.points.values()), axis=0))
            print(
                f"  {name:>8} {truth.cameras[name].f:8.1f} {cam.f:8.1f} {100 * cmp.focal_error[name]:6.2f}% "
                f"{cmp.rotation_error_deg[name]:7.3f}° {info.azimuth_deg:5.0f}°/{info.elevation_deg:4.0f}° "
                f"{az:7.2f}°/{el:5.2f}°"
            )
        print(f"  3D points: {1e1 * cmp.point_rms:.2f} mm RMS from the truth after similarity alignment\n")
        cameras = result.to_camera_set()
    if cameras is None:
        return 2
    _demo_fit(annotations, cameras, scene.truth.subject_vertices, out)
    _demo_expressions(out)
    return 0


def _demo_expressions(out: Path) -> None:
    from facesynth.animation import default_camera
    from facesynth.expression import regional_weights, render_blend, synthetic_subject, weight_column
    from facesynth.images import save_image
    from facesynth.render import TexturedMesh
    from facesynth.template import load_template

    template = load_template()
    subject = synthetic_subject(7, textures=True)
    mesh = TexturedMesh.from_template(template)
    camera = default_camera(subject, 384)
    lower = {"lower_face_left": {"happy": 1.0}, "lower_face_right": {"happy": 1.0}}
    blends = {
        "neutral": weight_column(subject, {}),
        "worried": weight_column(subject, {"surprised": 0.5, "sad": 0.5}),
        "fake_smile": regional_weights(subject, template, lower),
    }
    print("\nBlending a synthetic subject's expressions (§4):")
    for name, weights in blends.items():
        start = time.perf_counter()
        image = render_blend(camera, subject, weights, mesh)
        path = out / f"blend_{name}.png"
        save_image(path, image)
        print(f"  {name:<12} {path}  ({(time.perf_counter() - start) * 1e3:.0f} ms)")


def _demo_fit(annotations: Annotations, cameras: CameraSet, truth: np.ndarray, out: Path) -> None:
    from facesynth.fit import face_error_mm, fit_annotations
    from facesynth.meshio import write_obj
    from facesynth.template import load_template

    template = load_template()
    print("Fitting the generic head (§2.2, §2.3); mean error over the narrow face after alignment:")
    print(f"  {'untouched template':<42} {face_error_mm(template.vertices, truth):5.2f} mm")
    n_pose, n_refine = len(annotations.points_for("pose")), len(annotations.points_for("refine"))
    runs = [
        (f"{n_pose} pose points (§2.2)", {"refinements": 0}),
        (f"{n_pose} pose + {n_refine} refine points (§2.3)", {"refinements": 1}),
        (
            f"{n_pose} + {n_refine} points with the shape prior",
            {"refinements": 1, "prior": ("identity", "expression")},
        ),
    ]
    for label, kwargs in runs:
        start = time.perf_counter()
        fit = fit_annotations(annotations, cameras, template, **kwargs)  # type: ignore[arg-type]
        elapsed = time.perf_counter() - start
        print(f"  {label:<42} {face_error_mm(fit.vertices, truth):5.2f} mm  ({elapsed * 1e3:.0f} ms)")
    mesh = out / "fitted.obj"
    write_obj(mesh, template, fit.vertices, comment="facesynth demo: 13 + 99 points with the shape prior")
    print(f"  wrote {mesh}")


def register_synth(sub: Subcommands) -> None:
    synth = sub.add_parser("synth", help="write a synthetic scene: annotations.json and truth.json")
    synth.add_argument("-o", "--output", required=True, help="folder to write into")
    synth.add_argument("--seed", type=int, default=0, help="random seed of the scene (default 0)")
    synth.add_argument("--views", type=int, default=5, help="number of views (cameras), 2-8 (default 5)")
    synth.add_argument("--points", default="pose13", help="landmark set: pose13, ibug68 or dense112")
    synth.add_argument("--refine", help="landmark set marked as refine points (e.g. dense112)")
    synth.add_argument("--sigma", type=float, default=0.5, help="pixel noise σ (default 0.5)")
    synth.set_defaults(func=_cmd_synth)


def register_demo(sub: Subcommands) -> None:
    demo = sub.add_parser("demo", help="pose recovery and fitting on a generated scene, against the truth")
    demo.add_argument("--seed", type=int, default=7, help="random seed of the scene (default 7)")
    demo.add_argument("--views", type=int, default=5, help="number of views (cameras), 2-8 (default 5)")
    demo.add_argument("--points", default="pose13", help="landmark set: pose13, ibug68 or dense112")
    demo.add_argument("--sigma", type=float, default=0.5, help="pixel noise σ (default 0.5)")
    demo.add_argument("-o", "--output", help="folder for the scene's files (default: a new temporary folder)")
    demo.set_defaults(func=_cmd_demo)
