"""The ``facesynth`` command."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from facesynth.annotations import Annotations, load_annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet, load_cameras, save_cameras
from facesynth.errors import FacesynthError, InputError
from facesynth.pose import PoseResult, compare_poses, recover_pose

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from facesynth.render import TexturedMesh
    from facesynth.texture import Photo

__all__ = ["main"]


def _azimuth_elevation(direction: np.ndarray) -> tuple[float, float]:
    d = direction / np.linalg.norm(direction)
    return float(np.degrees(np.arctan2(d[0], d[2]))), float(np.degrees(np.arcsin(np.clip(d[1], -1, 1))))


def _camera_lines(result: PoseResult) -> list[str]:
    centre = np.mean(list(result.points.values()), axis=0)
    lines = []
    for name, cam in result.cameras.items():
        az, el = _azimuth_elevation(cam.centre - centre)
        dist = float(np.linalg.norm(cam.centre - centre))
        lines.append(
            f"{name:>12}  f={cam.f:8.1f} px  azimuth={az:7.2f}°  elevation={el:6.2f}°  "
            f"distance={dist:7.2f}  rms={result.camera_rms_px[name]:.3f} px"
        )
    return lines


def _cmd_pose(args: argparse.Namespace) -> int:
    annotations = load_annotations(args.annotations)
    known = None
    if args.intrinsics:
        known = {n: c.f for n, c in load_cameras(args.intrinsics).cameras.items() if n in annotations.images}
    start = time.perf_counter()
    result = recover_pose(
        annotations,
        method=args.method,
        focal_mode=args.focal,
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
    for line in _camera_lines(result):
        print(line)
    print(
        f"RMS reprojection error {result.rms_px:.3f} px over {len(result.cameras)} images and "
        f"{len(result.points)} points ({args.method}, focal {args.focal}, {result.iterations} "
        f"iterations, {elapsed * 1e3:.0f} ms)"
    )
    if args.estimate_k1:
        print(
            f"radial distortion k1 = {result.k1:+.4f} (the cameras are pinholes for marks undistorted by it)"
        )
    save_cameras(args.output, result.to_camera_set())
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    from facesynth.export import write_obj
    from facesynth.fit import fit_annotations
    from facesynth.template import load_template

    annotations = load_annotations(args.annotations)
    cameras = load_cameras(args.cameras)
    template = load_template()
    start = time.perf_counter()
    result = fit_annotations(
        annotations,
        cameras,
        template,
        kernel=args.kernel,
        smoothing=args.smoothing,
        rigid=not args.no_rigid,
        refinements=args.refinements,
        prior=() if args.prior == "none" else tuple(args.prior.split("+")),
    )
    elapsed = time.perf_counter() - start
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
    write_obj(args.output, template, result.vertices, comment=f"fitted to {args.annotations}")
    print(
        f"wrote {args.output} ({template.n_vertices} vertices, {len(result.targets)} constraints, "
        f"{elapsed * 1e3:.0f} ms)"
    )
    return 0


def _load_photos(annotations_path: str, cameras_path: str) -> list[Photo]:
    from facesynth.images import load_image
    from facesynth.texture import Photo

    annotations = load_annotations(annotations_path)
    cameras = load_cameras(cameras_path).cameras
    photos = []
    for name in annotations.images:
        path = annotations.image_path(name)
        if path is None:
            raise InputError(f"{annotations_path}: image {name!r} has no file path")
        if name not in cameras:
            raise InputError(f"{cameras_path}: no camera for image {name!r}")
        image = load_image(path)
        info = annotations.images[name]
        if image.shape[:2] != (info.height, info.width):
            raise InputError(
                f"image {name!r}: {path.name} is {image.shape[1]}x{image.shape[0]} but the annotations "
                f"say {info.width}x{info.height}"
            )
        photos.append(Photo(name=name, camera=cameras[name], image=image))
    if not photos:
        raise InputError(f"{annotations_path}: lists no photographs")
    return photos


def _part_photos_if_template(mesh: TexturedMesh, photos: list[Photo]) -> NDArray[np.int64] | None:
    """§3.4 photo assignments (eyes and teeth frontal, ears from the side) for a mesh in the
    template's topology; None for any other mesh."""
    from facesynth.template import load_template
    from facesynth.texture.parts import part_photos

    template = load_template()
    if len(mesh.vertices) != template.n_vertices:
        return None
    return part_photos(template, mesh.vertices, photos, triangles=mesh.triangles)


def _cmd_texture(args: argparse.Namespace) -> int:
    from facesynth.images import save_image
    from facesynth.render import TexturedMesh
    from facesynth.texture import extract_atlas

    photos = _load_photos(args.annotations, args.cameras)
    mesh = TexturedMesh.from_obj(args.mesh, scale=args.mesh_scale)
    start = time.perf_counter()
    consistency = not args.no_colour_consistency
    note = ""
    bar = tqdm(total=2 + 2 * len(photos), desc="texture", unit="step", file=sys.stderr, leave=False)

    def progress(label: str) -> None:
        bar.set_postfix_str(label)
        bar.update()

    if args.kind == "cylindrical":
        from facesynth.export import write_textured_obj
        from facesynth.texture.cylinder import extract_cylindrical

        atlas, cyl_mesh = extract_cylindrical(mesh, photos, size=args.size, colour_consistency=consistency)
        obj = Path(args.output).with_suffix(".obj")
        write_textured_obj(obj, cyl_mesh, texture_file=Path(args.output).name)
        note = f"; the mesh with cylindrical UVs is {obj}"
    elif len(mesh.texture_groups()) > 1:
        from facesynth.fileio import atomic_write_bytes
        from facesynth.texture.materials import extract_material_textures

        textures = extract_material_textures(
            mesh,
            photos,
            size=args.size,
            colour_consistency=consistency,
            progress=progress,
            triangle_photos=_part_photos_if_template(mesh, photos),
        )
        out = Path(args.output)
        lines = []
        for name, tex_m in textures.items():
            file = out.with_name(f"{out.stem}_{name}.png")
            save_image(file, tex_m.texture)
            lines.append(f"newmtl {name}\nKd 1 1 1\nmap_Kd {file.name}\n")
        atomic_write_bytes(out.with_suffix(".mtl"), "\n".join(lines).encode())
        atlas = next(iter(textures.values()))
        note = (
            f"; one texture per material ({len(textures)}): {out.stem}_<material>.png, listed in "
            f"{out.with_suffix('.mtl').name}"
        )
    else:
        atlas = extract_atlas(mesh, photos, size=args.size, colour_consistency=consistency, progress=progress)
    bar.close()
    elapsed = time.perf_counter() - start
    save_image(args.output, atlas.texture)
    seen_path = Path(args.output).with_name(Path(args.output).stem + "_seen.png")
    save_image(seen_path, atlas.seen.astype(np.float64))
    print(
        f"wrote {args.output} ({args.size}x{args.size} from {len(photos)} photographs, {elapsed:.1f} s); "
        f"{100 * atlas.unseen_fraction:.1f} % of the UV area unseen and filled, mask in {seen_path}{note}"
    )
    return 0


def _render_camera(args: argparse.Namespace) -> Camera:
    from facesynth.rotation import view_direction, view_rotation

    if args.view is not None:
        if not args.cameras:
            raise InputError("--view needs --cameras")
        cameras = load_cameras(args.cameras).cameras
        if args.view not in cameras:
            raise InputError(f"--view: no camera {args.view!r} in {args.cameras} (has {sorted(cameras)})")
        return cameras[args.view]
    if args.azimuth is None:
        raise InputError("give --view NAME or a free viewpoint with --azimuth (and --elevation, --focal)")
    R = view_rotation(args.azimuth, args.elevation)
    centre = np.asarray(args.target, dtype=np.float64) + args.distance * view_direction(
        args.azimuth, args.elevation
    )
    return Camera.centred(R, -R @ centre, args.focal, args.size, args.size)


def _cmd_render(args: argparse.Namespace) -> int:
    from facesynth.images import load_image, save_image
    from facesynth.render import TexturedMesh, render_textured
    from facesynth.texture.view_dependent import ViewDependentRenderer

    mesh = TexturedMesh.from_obj(args.mesh, scale=args.mesh_scale)
    camera = _render_camera(args)
    texture: object = load_image(args.texture) if args.texture else None
    groups = mesh.texture_groups()
    if args.texture and len(groups) > 1:
        # One texture per material, as `facesynth texture` writes them beside the main file.
        base = Path(args.texture)
        per_material = {}
        for k, (name, _, _) in enumerate(groups):
            file = base.with_name(f"{base.stem}_{name}.png")
            if k == 0 and not file.is_file():
                file = base  # `facesynth build` names the largest material's texture plainly
            if not file.is_file():
                raise InputError(f"--texture: the mesh has several materials; {file.name} is missing")
            per_material[name] = load_image(file)
        texture = per_material
    start = time.perf_counter()
    if args.view_dependent:
        if not (args.annotations and args.cameras):
            raise InputError("--view-dependent needs --annotations (the photographs) and --cameras")
        photos = _load_photos(args.annotations, args.cameras)
        renderer = ViewDependentRenderer(
            mesh,
            photos,
            neighbours=args.neighbours,
            triangle_photos=_part_photos_if_template(mesh, photos),
        )
        if isinstance(texture, dict):
            texture = None  # the fallback takes a single texture
        image, _ = renderer.render(camera, fallback_texture=texture)  # type: ignore[arg-type]
    else:
        if texture is None:
            raise InputError("--texture is needed unless --view-dependent")
        image, _ = render_textured(camera, mesh, texture)  # type: ignore[arg-type]
    save_image(args.output, image)
    print(
        f"wrote {args.output} ({camera.width}x{camera.height}, {(time.perf_counter() - start) * 1e3:.0f} ms)"
    )
    return 0


def _cmd_demo_subject(args: argparse.Namespace) -> int:
    from facesynth.expression import synthetic_subject
    from facesynth.expression.io import save_subject
    from facesynth.template import load_template

    subject = synthetic_subject(args.seed, textures=True, texture_size=args.texture_size)
    path = save_subject(args.output, subject, load_template())
    print(f"wrote {path}: {', '.join(subject.names)}")
    return 0


def _parse_weights(text: str) -> dict[str, float]:
    weights: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        try:
            if not sep:
                raise ValueError
            weights[name.strip()] = float(value)
        except ValueError:
            raise InputError(
                f"--weights: expected name=weight pairs like 'happy=0.5,sad=0.5', got {part!r}"
            ) from None
    return weights


def _cmd_blend(args: argparse.Namespace) -> int:
    from facesynth.animation import default_camera
    from facesynth.expression import render_blend, weight_column
    from facesynth.expression.io import load_subject
    from facesynth.images import save_image
    from facesynth.render import TexturedMesh
    from facesynth.template import load_template

    subject = load_subject(args.subject)
    template = load_template()
    camera = default_camera(subject, args.size, args.azimuth, args.elevation)
    weights = weight_column(subject, _parse_weights(args.weights))
    image = render_blend(
        camera, subject, weights, TexturedMesh.from_template(template),
        gaze_deg=(args.gaze[0], args.gaze[1]), rigid_groups=dict(template.rigid_groups),
    )  # fmt: skip
    save_image(args.output, image)
    print(f"wrote {args.output}")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from facesynth.animation import load_timeline, render_frames, write_animation
    from facesynth.expression.io import load_subject
    from facesynth.template import load_template

    timeline = load_timeline(args.timeline)
    subject = load_subject(args.subject)
    fps = args.fps or timeline.fps
    n = len(timeline.frame_times(fps))
    frames = render_frames(timeline, subject, load_template(), size=args.size, fps=fps)
    with tqdm(total=n, desc="animate", unit="frame", file=sys.stderr, leave=False) as bar:

        def tick() -> None:
            bar.update()

        count = write_animation(args.output, frames, fps, progress=tick)
    print(f"wrote {args.output} ({count} frames at {fps:g} fps, {args.size}x{args.size})")
    return 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from facesynth.synth import make_scene, write_scene

    scene = make_scene(
        args.seed, n_cameras=args.cameras, landmarks=args.points, refine=args.refine, sigma_px=args.sigma
    )
    ann, truth = write_scene(scene, args.output)
    print(f"wrote {ann} and {truth}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from facesynth.synth import MILD_EXPRESSIONS, make_scene, write_scene

    scene = make_scene(
        args.seed,
        n_cameras=args.cameras,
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
            az, el = _azimuth_elevation(cam.centre - np.mean(list(result.points.values()), axis=0))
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
    from facesynth.export import write_obj
    from facesynth.fit import face_error_mm, fit_annotations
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="facesynth",
        description="Textured 3D face models from photographs (Pighin et al., SIGGRAPH 1998).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    pose = sub.add_parser("pose", help="recover cameras and 3D feature points from marked photographs (§2.1)")
    pose.add_argument("annotations", help="facesynth/annotations@1 file")
    pose.add_argument("-o", "--output", required=True, help="facesynth/cameras@1 file to write")
    pose.add_argument(
        "--method",
        choices=["paper", "lm"],
        default="lm",
        help="paper: §2.1 alone; lm: then bundle adjustment (default)",
    )
    pose.add_argument(
        "--focal",
        choices=["per-camera", "shared", "fixed"],
        default="per-camera",
        help="focal lengths: one unknown per image (default), one shared unknown, or known",
    )
    pose.add_argument(
        "--intrinsics",
        help="cameras@1 file whose focal lengths are the known ones (with --focal fixed)",
    )
    pose.add_argument(
        "--estimate-k1",
        action="store_true",
        help="also estimate one radial distortion coefficient k1 for all photographs (with --method lm)",
    )
    pose.add_argument(
        "--loss",
        choices=["linear", "huber", "soft_l1", "cauchy", "arctan"],
        default="linear",
        help="robust loss of the bundle adjustment",
    )
    pose.add_argument(
        "--loss-scale",
        type=float,
        default=1.0,
        help="pixels beyond which the robust loss down-weights (default 1)",
    )
    pose.set_defaults(func=_cmd_pose)

    fit = sub.add_parser("fit", help="fit the generic head to pose and refine points (§2.2, §2.3)")
    fit.add_argument("annotations", help="facesynth/annotations@1 file")
    fit.add_argument("--cameras", required=True, help="facesynth/cameras@1 file from `facesynth pose`")
    fit.add_argument("-o", "--output", required=True, help="OBJ file to write (template topology, UVs)")
    fit.add_argument(
        "--kernel", choices=["paper", "thin_plate", "linear", "cubic", "gaussian"], default="paper"
    )
    fit.add_argument(
        "--smoothing", type=float, default=0.0, help="RBF smoothing for noisy points (default 0)"
    )
    fit.add_argument(
        "--refinements", type=int, default=1, help="refinement rounds with the refine points (default 1)"
    )
    fit.add_argument(
        "--prior",
        choices=["none", "identity", "identity+expression"],
        default="none",
        help="fit the template's shape modes first, then let the RBF absorb the rest (beyond the paper)",
    )
    fit.add_argument("--no-rigid", action="store_true", help="let eyeballs and teeth deform with the warp")
    fit.add_argument("--report", action="store_true", help="print per-stage residuals")
    fit.set_defaults(func=_cmd_fit)

    tex = sub.add_parser("texture", help="extract a texture from the photographs (§3.2, UV atlas)")
    tex.add_argument(
        "--annotations", required=True, help="annotations file listing the photographs (points optional)"
    )
    tex.add_argument("--cameras", required=True, help="cameras@1 file with a camera per photograph")
    tex.add_argument("--mesh", required=True, help="OBJ with texture coordinates (a fitted head or any mesh)")
    tex.add_argument("-o", "--output", required=True, help="texture PNG to write")
    tex.add_argument(
        "--kind",
        choices=["atlas", "cylindrical"],
        default="atlas",
        help="atlas: the mesh's own UVs (default); cylindrical: the paper's map (also writes an OBJ "
        "with its UVs)",
    )
    tex.add_argument("--size", type=int, default=2048, help="texture size in texels (default 2048)")
    tex.add_argument(
        "--mesh-scale", type=float, default=1.0, help="multiply the mesh's coordinates (e.g. 100: m -> cm)"
    )
    tex.add_argument(
        "--no-colour-consistency", action="store_true", help="blend photographs without gain/offset matching"
    )
    tex.set_defaults(func=_cmd_texture)

    ren = sub.add_parser("render", help="render a textured mesh from a camera or a free viewpoint")
    ren.add_argument("--mesh", required=True, help="OBJ with texture coordinates")
    ren.add_argument("--texture", help="texture image (needed unless --view-dependent)")
    ren.add_argument("--cameras", help="cameras@1 file (for --view and --view-dependent)")
    ren.add_argument("--view", help="name of the camera to render from (it need not have a photograph)")
    ren.add_argument("--azimuth", type=float, help="free viewpoint: azimuth in degrees")
    ren.add_argument("--elevation", type=float, default=0.0, help="free viewpoint: elevation in degrees")
    ren.add_argument("--focal", type=float, default=2000.0, help="free viewpoint: focal length in pixels")
    ren.add_argument("--distance", type=float, default=70.0, help="free viewpoint: distance in mesh units")
    ren.add_argument(
        "--target", type=float, nargs=3, default=(0.0, 0.0, 0.0), help="free viewpoint: point looked at"
    )
    ren.add_argument("--size", type=int, default=1024, help="free viewpoint: image size")
    ren.add_argument("--view-dependent", action="store_true", help="blend the nearest photographs (§3.3)")
    ren.add_argument("--annotations", help="annotations listing the photographs (with --view-dependent)")
    ren.add_argument("--neighbours", type=int, default=2, help="photographs blended per view (2 = the paper)")
    ren.add_argument("--mesh-scale", type=float, default=1.0)
    ren.add_argument("-o", "--output", required=True, help="image to write")
    ren.set_defaults(func=_cmd_render)

    dsub = sub.add_parser("demo-subject", help="write a synthetic subject in the paper's eight expressions")
    dsub.add_argument("-o", "--output", required=True, help="folder to write the subject into")
    dsub.add_argument("--seed", type=int, default=0)
    dsub.add_argument("--texture-size", type=int, default=512)
    dsub.set_defaults(func=_cmd_demo_subject)

    blend = sub.add_parser("blend", help="render a blend of a subject's expressions (§4)")
    blend.add_argument("--subject", required=True, help="subject folder (see demo-subject)")
    blend.add_argument(
        "--weights", required=True, help="e.g. 'surprised=0.5,sad=0.5' (the neutral takes the rest)"
    )
    blend.add_argument("-o", "--output", required=True, help="PNG to write")
    blend.add_argument("--size", type=int, default=512)
    blend.add_argument("--azimuth", type=float, default=15.0)
    blend.add_argument("--elevation", type=float, default=5.0)
    blend.add_argument("--gaze", type=float, nargs=2, default=(0.0, 0.0), metavar=("YAW", "PITCH"))
    blend.set_defaults(func=_cmd_blend)

    anim = sub.add_parser(
        "animate", help="render a timeline with a subject (§5, §6) to MP4, GIF or PNG frames"
    )
    anim.add_argument("timeline", help="facesynth/timeline@1 file")
    anim.add_argument(
        "--subject", required=True, help="subject folder; any subject with the timeline's expressions"
    )
    anim.add_argument("-o", "--output", required=True, help="OUT.mp4, OUT.gif, or a folder for PNG frames")
    anim.add_argument("--size", type=int, default=512)
    anim.add_argument("--fps", type=float, help="frame rate (default: the timeline's)")
    anim.set_defaults(func=_cmd_animate)

    synth = sub.add_parser("synth", help="write a synthetic scene: annotations.json and truth.json")
    synth.add_argument("-o", "--output", required=True, help="folder to write into")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--cameras", type=int, default=5, help="number of views, 2-8 (default 5)")
    synth.add_argument("--points", default="pose13", help="landmark set: pose13, ibug68 or dense112")
    synth.add_argument("--refine", help="landmark set marked as refine points (e.g. dense112)")
    synth.add_argument("--sigma", type=float, default=0.5, help="pixel noise σ (default 0.5)")
    synth.set_defaults(func=_cmd_synth)

    demo = sub.add_parser("demo", help="pose recovery and fitting on a generated scene, against the truth")
    demo.add_argument("--seed", type=int, default=7)
    demo.add_argument("--cameras", type=int, default=5)
    demo.add_argument("--points", default="pose13")
    demo.add_argument("--sigma", type=float, default=0.5)
    demo.add_argument("-o", "--output", help="folder for the scene's files (default: a new temporary folder)")
    demo.set_defaults(func=_cmd_demo)

    from facesynth.cli_project import add_project_commands

    add_project_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FacesynthError as exc:
        print(f"facesynth {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
