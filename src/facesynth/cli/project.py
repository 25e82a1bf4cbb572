"""``facesynth init | add | build | locate | export | calibrate | self-calibrate``: the project
commands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from facesynth.cli.common import UNIT_NAMES, UNIT_SCALE, Subcommands, counted, done_of, print_report, steps
from facesynth.errors import InputError
from facesynth.project.build import STAGES

__all__ = [
    "register_add",
    "register_build",
    "register_calibrate",
    "register_export",
    "register_init",
    "register_locate",
]


def _hints(values: list[str] | None, flag: str) -> dict[str, float]:
    out = {}
    for item in values or []:
        view, sep, deg = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[view] = float(deg)
        except ValueError:
            raise InputError(f"{flag}: expected VIEW=DEGREES, got {item!r}") from None
    return out


def _cmd_init(args: argparse.Namespace) -> int:
    from facesynth.project import BuildSettings, init_project

    settings = BuildSettings(camera_model=args.camera_model, landmark_model=args.landmark_model)
    project = init_project(args.project, subject=args.name, calibration=args.calibration, settings=settings)
    print(
        f"created {project.file} (subject {project.subject!r}, cameras {settings.camera_model}, "
        f"landmarks {settings.landmark_model})"
    )
    return 0


def _cmd_add(args: argparse.Namespace) -> int:
    from facesynth.project import add_photos

    project = add_photos(
        args.project,
        args.expression,
        args.photos,
        azimuth_deg=_hints(args.azimuth, "--azimuth"),
        elevation_deg=_hints(args.elevation, "--elevation"),
    )
    views = ", ".join(project.expressions[args.expression].photos)
    print(f"{args.project}: expression {args.expression!r} has views {views}")
    return 0


def _cmd_remove(args: argparse.Namespace) -> int:
    from facesynth.project import remove_expression, remove_view

    if args.view is None:
        remove_expression(args.project, args.expression)
        print(f"{args.project}: expression {args.expression!r} removed (its photographs and built files too)")
    else:
        project = remove_view(args.project, args.expression, args.view)
        left = ", ".join(project.expressions[args.expression].photos) or "none"
        print(f"{args.project}: view {args.view!r} removed from {args.expression!r} (views left: {left})")
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    from facesynth.expression.io import SUBJECT_FILE
    from facesynth.project import build_project
    from facesynth.project.layout import ProjectFiles

    report = build_project(
        args.project,
        only=args.only,
        echo=None if args.json else print,
        # A bar on a terminal only: through a pipe it would fill the log with its redraws.
        progress=not (args.quiet or args.json) and sys.stderr.isatty(),
        until=args.until,
    )
    if args.json:
        # One document on stdout, for scripts: every stage's status, time, summary, figures and
        # warnings; what failed and why; the subject written.
        stages: dict[str, dict[str, Any]] = {}
        for o in report.outcomes:
            stages.setdefault(o.expression, {})[o.stage] = {
                "status": o.status,
                "seconds": round(o.seconds, 2),
                "summary": o.message,
                "figures": dict(o.figures),
                "warnings": list(o.warnings),
            }
        doc = {
            "format": "facesynth/build-report@1",
            "expressions": stages,
            "failed": dict(report.failed),
            "subject": str(report.subject_dir / SUBJECT_FILE) if report.subject_dir is not None else None,
            "seconds": round(report.seconds, 2),
        }
        print(json.dumps(doc, indent=1))
        return 0 if report.ok else 2
    for name, why in report.failed.items():
        print(f"facesynth build: {name}: {why}", file=sys.stderr)
    for name, warnings in report.warnings.items():
        for w in warnings:
            print(f"facesynth build: {name}: warning: {w}", file=sys.stderr)
    if report.subject_dir is not None:
        print(f"subject: {report.subject_dir / SUBJECT_FILE}")
    print(f"log: {ProjectFiles(Path(args.project)).build_log}")
    return 0 if report.ok else 2


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from facesynth.images import PHOTO_SUFFIXES
    from facesynth.lens import calibrate_checkerboard, save_calibration

    frames: dict[str, list[Path]] = {}
    for folder in args.folders:
        p = Path(folder)
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in PHOTO_SUFFIXES)
        if not files:
            raise InputError(f"{p}: holds no images")
        frames[p.name] = files
    pattern = None
    if args.pattern:
        cols, _, rows = args.pattern.partition("x")
        try:
            pattern = (int(cols), int(rows))
        except ValueError:
            raise InputError(f"--pattern: expected COLSxROWS inner corners, got {args.pattern!r}") from None
    total = 3 * len(frames) - 1  # each camera's board and intrinsics, the others' rig poses
    with steps(total, "calibrate") as step:
        result = calibrate_checkerboard(frames, pattern=pattern, square_size=args.square, progress=step)
    save_calibration(args.output, result.calibration)
    print(f"board: {result.pattern[0]} x {result.pattern[1]} inner corners")
    for name, intr in result.calibration.cameras.items():
        rig = f", rig RMS {result.rig_rms_px[name]:.2f} px" if name in result.rig_rms_px else ""
        print(
            f"{name:>10}: f={intr.f:8.1f} px  centre=({intr.cx:6.1f}, {intr.cy:6.1f})  "
            f"k1={intr.distortion[0]:+.3f} k2={intr.distortion[1]:+.3f}  "
            f"{len(result.frames_used[name])} frames, RMS {result.per_camera_rms_px[name]:.2f} px{rig}"
        )
    print(f"wrote {args.output}")
    return 0


def _cmd_locate(args: argparse.Namespace) -> int:
    from facesynth.camera_file import save_cameras
    from facesynth.project.locate import locate_photo

    focal: str | float = args.focal
    if args.focal not in ("auto", "free"):
        try:
            focal = float(args.focal)
        except ValueError:
            raise InputError(f"--focal: expected pixels, 'auto' or 'free', got {args.focal!r}") from None
    with steps(2, "locate", enabled=not args.json) as step:
        step(Path(args.photo).name)
        located = locate_photo(args.project, args.expression, args.photo, focal=focal)
        step("write")
        save_cameras(args.output, located.camera_set())
    cam = located.camera
    if args.json:
        print_report(
            {
                "format": "facesynth/locate-report@1",
                "view": located.name,
                "output": str(args.output),
                "f_px": round(float(cam.f), 3),
                "focal_source": located.focal_source,
                "by": located.by,
                "feature_inliers": located.feature_inliers,
                "landmark_rms_px": round(float(located.result.rms_px), 4),
                "landmarks_kept": int(located.result.inliers.sum()),
                "landmarks": len(located.result.inliers),
                "width": cam.width,
                "height": cam.height,
                "centre": [round(float(c), 4) for c in cam.centre],
            }
        )
        return 0
    how = (
        f"placed by {located.feature_inliers} feature matches with the model's photographs"
        if located.by == "features"
        else f"RMS {located.result.rms_px:.2f} px over {int(located.result.inliers.sum())} of "
        f"{len(located.result.inliers)} landmarks"
    )
    print(f"{located.name}: f={cam.f:.1f} px ({located.focal_source}), {how}; wrote {args.output}")
    return 0


def _rig_targets(project: Any, subject: Any, *, needed: bool) -> dict[str, Any] | None:
    """The project's rig as ARKit-named morph targets (None without a rig). A rig made from an
    earlier build of the neutral is left out with a warning, or refused when ``needed`` (a
    take to play)."""
    from facesynth.errors import StaleRigError
    from facesynth.rig.io import load_current_rig

    try:
        rig = load_current_rig(project.files.rig, subject.expressions[subject.neutral].vertices)
    except StaleRigError as exc:
        if needed:
            raise
        print(f"facesynth export: warning: {exc}; left out", file=sys.stderr)
        return None
    return None if rig is None else rig.arkit_deltas()


def _cmd_export(args: argparse.Namespace) -> int:
    import numpy as np

    from facesynth.export import HeadMotion, timeline_motion, timeline_weights, write_glb
    from facesynth.expression.io import has_subject, load_subject
    from facesynth.project import load_project
    from facesynth.template import load_template

    project = load_project(args.project)
    subject_dir = project.files.subject
    if not has_subject(subject_dir):
        raise InputError(f"{args.project}: no subject yet (run facesynth build first)")
    subject = load_subject(subject_dir)
    animation = None
    motion = None
    fps = args.fps or 30.0
    if args.timeline:
        from facesynth.animation import load_timeline

        timeline = load_timeline(args.timeline)
        fps = args.fps or timeline.fps
        animation = timeline_weights(timeline, subject, fps=args.fps)
        if timeline.tracks.get("rig") and Path(args.output).suffix.lower() in (".usdz", ".usda", ".usdc"):
            raise InputError(
                "--timeline: its rig track plays in glTF only (.glb, .gltf); the USD export has no rig yet"
            )
        if timeline.tracks.get("pose") or timeline.tracks.get("gaze"):
            # Head pose and gaze as the skin's joints' animation, at the same samples.
            motion = timeline_motion(timeline, fps=args.fps)
    from facesynth.export.usd import USD_SUFFIXES

    written = [str(args.output)]
    if args.take and Path(args.output).suffix.lower() in USD_SUFFIXES:
        raise InputError("--take: glTF only (.glb, .gltf); the USD export has no rig yet")
    if Path(args.output).suffix.lower() in USD_SUFFIXES:
        from facesynth.export.usd import write_usd

        usd = write_usd(
            args.output, subject, load_template(), weights_over_time=animation, motion=motion, fps=fps
        )
        written += list(usd.texture_files)
        report: dict[str, Any] = {
            "points": usd.points,
            "faces": usd.faces,
            "blend_shapes": list(usd.blend_shapes),
            "variants": list(usd.variants),
            "animation_frames": usd.animation_frames,
            "bytes": usd.bytes,
        }
        line = (
            f"wrote {args.output}: {usd.points} points, {usd.faces} faces, blend shapes "
            f"{', '.join(usd.blend_shapes) or '(none)'}, expression variants {', '.join(usd.variants)}"
            + (f", animation of {usd.animation_frames} frames" if usd.animation_frames else "")
            + f" ({usd.bytes / 1e6:.1f} MB"
            + (f"; textures in {Path(usd.texture_files[0]).parent}/)" if usd.texture_files else ")")
        )
    else:
        rig_timeline = bool(args.timeline) and bool(timeline.tracks.get("rig"))
        needed = bool(args.take) or rig_timeline
        extra = _rig_targets(project, subject, needed=needed) if args.rig else None
        if rig_timeline and not extra:
            raise InputError(
                "--timeline: its rig track needs the project's rig (run facesynth rig first; not "
                "with --no-rig)"
            )
        if args.take:
            if args.timeline:
                raise InputError("--take: give a timeline or a take, not both")
            if not extra:
                raise InputError(
                    "--take: the project has no rig to play it (run facesynth rig first; not with --no-rig)"
                )
            from facesynth.rig import ARKIT_NAMES, read_live_link_csv

            take = read_live_link_csv(args.take, fps=args.take_fps)
            if len(take.times_s) < 2:
                raise InputError(f"--take: {args.take} has one frame; an animation needs two or more")
            animation = (take.times_s, {n: take.weights[:, k] for k, n in enumerate(ARKIT_NAMES)})
            # The head's yaw, pitch and roll (radians, facesynth's convention, as facesynth track
            # writes them) as the head joint's animation; the eyes turn with the gaze shapes'
            # morph targets, so their joints stay still.
            n = len(take.times_s)
            motion = HeadMotion(
                times=take.times_s,
                rotation_deg=np.degrees(take.rotations[:, :3]),
                translation=np.zeros((n, 3)),
                gaze_deg=np.zeros((n, 2)),
            )
        with counted("export", enabled=not args.json) as progress:
            summary = write_glb(
                args.output,
                subject,
                load_template(),
                weights_over_time=animation,
                motion=motion,
                variants=args.variants,
                progress=progress,
                extra_targets=extra,
            )
        report = {
            "vertices": summary.vertices,
            "primitives": summary.primitives,
            "morph_targets": list(summary.targets),
            "variants": list(summary.variants),
            "animation_frames": summary.animation_frames,
            "bytes": summary.bytes,
        }
        line = (
            f"wrote {args.output}: {summary.vertices} vertices, {summary.primitives} materials, morph "
            f"targets {', '.join(summary.targets) or '(none)'}"
            + (f", material variants {', '.join(summary.variants)}" if summary.variants else "")
            + (f", animation of {summary.animation_frames} frames" if summary.animation_frames else "")
            + f" ({summary.bytes / 1e6:.1f} MB)"
        )
    if args.obj_dir:
        written += _export_objs(project, subject, Path(args.obj_dir), args.units)
    if args.json:
        print_report(
            {
                "format": "facesynth/export-report@1",
                "output": str(args.output),
                **report,
                "obj_units": args.units if args.obj_dir else None,
                "files": written,
            }
        )
        return 0
    print(line)
    if args.obj_dir:
        print(f"wrote OBJ ({UNIT_NAMES[args.units]}) + MTL + PNG per expression under {args.obj_dir}/")
    return 0


def _export_objs(project: Any, subject: Any, out: Path, units: str) -> list[str]:
    """Each expression of the subject (aligned to the neutral, as in the GLB) as OBJ (in
    ``units``) + its MTL and textures under ``out/NAME/``; the files written."""
    import shutil

    from facesynth.meshio import write_obj
    from facesynth.template import load_template

    scale = UNIT_SCALE[units]
    template = load_template()
    written = []
    for name in subject.names:
        src = project.folder(name)
        dest = out / name
        dest.mkdir(parents=True, exist_ok=True)
        for f in src.textured_mesh_files():
            if f == src.mesh.name:
                # OBJ has no unit: the one asked for is written, and said in a comment. The
                # subject's vertices (each expression aligned to the neutral), not the fit's.
                vertices = subject.expressions[name].vertices * scale
                write_obj(dest / f, template, vertices, comment=f"units: {UNIT_NAMES[units]}",
                          mtllib=src.mtl.name)  # fmt: skip
            else:
                shutil.copyfile(src.root / f, dest / f)
            written.append(str(dest / f))
    return written


def register_init(sub: Subcommands) -> None:
    init = sub.add_parser("init", help="create a project folder (project.json)")
    init.add_argument("project", help="folder to create the project in")
    init.add_argument("--name", help="the person's name (default: the folder's name)")
    init.add_argument("--calibration", help="facesynth/calibration@1 file of the cameras (copied in)")
    init.add_argument(
        "--camera-model",
        choices=["per-photo", "same-intrinsics", "fixed-rig"],
        default="per-photo",
        help="were the expressions photographed with the same cameras? per-photo: each expression's "
        "cameras on their own (default); same-intrinsics: a photograph's name is its camera, focal "
        "length shared; fixed-rig: also the cameras' poses relative to each other shared",
    )
    init.add_argument(
        "--landmark-model",
        choices=["auto", "dlib", "mediapipe"],
        default="auto",
        help="which model finds the landmarks: mediapipe (Apache-2.0; needs MediaPipe installed, see "
        "the README), dlib (its training images are for non-commercial research) or auto (default: "
        "mediapipe where it is installed, else dlib)",
    )
    init.set_defaults(func=_cmd_init)


def register_add(sub: Subcommands) -> None:
    add = sub.add_parser("add", help="add photographs of one expression to a project")
    add.add_argument("project", help="the project folder (facesynth init)")
    add.add_argument("--expression", required=True, help="the expression's name, e.g. neutral")
    add.add_argument("photos", nargs="+", help="photographs; each view is named after its file's stem")
    add.add_argument("--azimuth", action="append", metavar="VIEW=DEG", help="view hint (optional)")
    add.add_argument("--elevation", action="append", metavar="VIEW=DEG", help="view hint (optional)")
    add.set_defaults(func=_cmd_add)


def register_remove(sub: Subcommands) -> None:
    remove = sub.add_parser("remove", help="remove an expression, or one photograph of it, from a project")
    remove.add_argument("project", help="the project folder")
    remove.add_argument("--expression", required=True, help="the expression's name")
    remove.add_argument("--view", help="remove only this photograph (view) of the expression")
    remove.set_defaults(func=_cmd_remove)


def register_build(sub: Subcommands) -> None:
    build = sub.add_parser("build", help="landmarks, pose, fit and texture for every expression")
    build.add_argument("project", help="the project folder")
    build.add_argument(
        "--expression",
        dest="only",
        action="append",
        metavar="NAME",
        help="build only this expression (repeatable; default every one)",
    )
    # The earlier name of --expression, still accepted.
    build.add_argument("--only", dest="only", action="append", help=argparse.SUPPRESS)
    build.add_argument("--quiet", action="store_true", help="no progress bar")
    build.add_argument(
        "--json", action="store_true", help="print one JSON report (stages, figures, warnings), not the log"
    )
    build.add_argument(
        "--until",
        choices=list(STAGES),
        default=STAGES[-1],
        help="stop after this stage",
    )
    build.set_defaults(func=_cmd_build)


def register_locate(sub: Subcommands) -> None:
    loc = sub.add_parser("locate", help="recover the camera of a new photograph of a built expression")
    loc.add_argument("project", help="the project folder, with the expression built")
    loc.add_argument("--expression", required=True, help="the built expression the photograph shows")
    loc.add_argument("photo", help="the photograph to place")
    loc.add_argument(
        "-o", "--output", required=True, help="cameras@1 file to write (camera named after the stem)"
    )
    loc.add_argument(
        "--focal", default="auto", help="pixels, 'free' or 'auto' (default: the expression's cameras')"
    )
    loc.add_argument("--json", action="store_true", help="print one JSON report of the camera found")
    loc.set_defaults(func=_cmd_locate)


def register_rig(sub: Subcommands) -> None:
    rig = sub.add_parser(
        "rig",
        help="make the person's ARKit-compatible rig (52 shapes) from the built subject",
        description=(
            "Every ICT-FaceKit expression shape carried onto the person's neutral by deformation "
            "transfer, then corrected so that their combinations reproduce the captured "
            "expressions; written to PROJECT/rig/ (facesynth/rig@1)."
        ),
    )
    rig.add_argument("project", help="the project folder, with its subject built")
    rig.add_argument(
        "--no-correct",
        action="store_true",
        help="keep the transferred shapes as they are (no example-based correction)",
    )
    rig.add_argument(
        "--assign",
        action="append",
        default=[],
        metavar="SHAPE=EXPRESSION",
        help="make an ARKit shape the template lacks from a captured expression (e.g. tongueOut=tongue-out)",
    )
    rig.add_argument("--json", action="store_true", help="print one JSON report")
    rig.set_defaults(func=_cmd_rig)


def _cmd_rig(args: argparse.Namespace) -> int:
    from facesynth.project.rig import rig_project

    assign = {}
    for item in args.assign:
        shape, sep, expr = item.partition("=")
        if not sep or not shape or not expr:
            raise InputError(f"--assign: expected SHAPE=EXPRESSION, got {item!r}")
        assign[shape] = expr
    with steps(1, "rig", enabled=not args.json) as step:
        step("transfer and correct")
        report = rig_project(args.project, correct=not args.no_correct, assign=assign)
    doc = report.document()
    if args.json:
        print_report(doc)
        return 0
    print(f"rig: {doc['shapes']} shapes in {doc['seconds']:.1f} s -> {report.path}")
    for name, before in doc["error_before_mm"].items():
        after = doc["error_after_mm"][name]
        print(f"  {name}: reproduced within {before:.2f} mm before the correction, {after:.2f} mm after")
    return 0


def register_track(sub: Subcommands) -> None:
    tr = sub.add_parser(
        "track",
        help="turn a video of a face into a take of the person's rig (Live Link Face CSV)",
        description=(
            "Per frame: the face's landmarks (the project's detector), then the head's pose and "
            "the rig's weights by bounded least squares, smoothed over time; the first frame (a "
            "relaxed face) calibrates the neutral, so the actor need not be the project's person. "
            "Needs facesynth rig. facesynth export --take plays the result."
        ),
    )
    tr.add_argument("project", help="the project folder, with its rig made")
    tr.add_argument("frames", nargs="+", help="one video file, or image files in order")
    tr.add_argument(
        "--view",
        dest="views",
        action="append",
        nargs="+",
        default=[],
        metavar="FRAMES",
        help="another synchronised view of the same take (a video file, or image files in order; "
        "frame k of each view is one instant); repeat for more views. All views are solved together",
    )
    tr.add_argument(
        "-o",
        "--output",
        required=True,
        help="the take to write: TAKE.csv (Live Link Face's format) or TAKE.json (a timeline@1 with a rig "
        "track, which facesynth animate and export --timeline play)",
    )
    tr.add_argument("--fps", type=float, help="the frames' rate (default: the video's; 30 for image files)")
    tr.add_argument(
        "--focal", type=float, help="the camera's focal length in pixels (default: the frame's longer side)"
    )
    tr.add_argument(
        "--cameras",
        help="a facesynth/cameras@1 file with one camera per view, in the views' order (e.g. a build's "
        "cameras.json from photographs of the same cameras): their focal lengths and principal points "
        "are used (placed at the calibration frame); better than --focal's one guess for several views",
    )
    tr.add_argument(
        "--calibrate", type=int, default=0, help="the frame of a relaxed face (default 0, the first)"
    )
    tr.add_argument(
        "--photometric",
        action="store_true",
        help="refine each frame by how the face's surface looked in the calibration frame (closer "
        "weights than the landmarks give, about 30 ms a frame more on 2 cores)",
    )
    tr.add_argument(
        "--side-by-side",
        metavar="OUT",
        help="also write the input beside the person's rig driven by it (one row per view): OUT.mp4, "
        "OUT.gif, or a folder for PNG frames",
    )
    tr.add_argument("--json", action="store_true", help="print one JSON report")
    where = tr.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        help="track in ranges of frames on a local Dask cluster of this many worker processes "
        "(pip install 'facesynth[dask]'); each range calibrates on the calibration frame and starts "
        "--warmup-frames before itself",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="track in ranges of frames on a running Dask scheduler's workers",
    )
    tr.add_argument(
        "--chunk-frames",
        type=int,
        default=300,
        help="frames per range with --workers/--scheduler (default 300)",
    )
    tr.add_argument(
        "--warmup-frames",
        type=int,
        default=15,
        help="frames tracked before each range and dropped, so that it starts as the sequential run "
        "would (default 15)",
    )
    tr.set_defaults(func=_cmd_track)


def _cmd_track(args: argparse.Namespace) -> int:
    import numpy as np

    from facesynth.project.track import read_frames, track_frames, write_take
    from facesynth.rig.photometric import PhotometricOptions
    from facesynth.rig.track import TrackOptions

    if Path(args.output).suffix.lower() not in (".csv", ".json"):  # said before the frames are read
        raise InputError(f"--output: expected a .csv or .json file, got {Path(args.output).name!r}")
    given = None
    if args.cameras:
        from facesynth.camera_file import load_cameras

        given = list(load_cameras(args.cameras).cameras.values())
    opened = [read_frames(v) for v in (args.frames, *args.views)]
    video_fps = next((f for _, f in opened if f), None)
    fps = args.fps or video_fps or 30.0
    options = TrackOptions(photometric=PhotometricOptions()) if args.photometric else None
    if args.workers is not None or args.scheduler is not None:
        from facesynth.batch import connect
        from facesynth.batch.track import track_in_chunks

        with (
            connect(workers=args.workers, scheduler=args.scheduler) as client,
            counted("track", enabled=not args.json) as bar,
        ):
            report = track_in_chunks(
                client, args.project, [args.frames, *args.views], fps=fps, chunk_frames=args.chunk_frames,
                warmup_frames=args.warmup_frames, calibrate_frame=args.calibrate, focal_px=args.focal,
                cameras=given, options=options, progress=done_of(bar, "tracking"),
            )  # fmt: skip
    else:
        with counted("track", enabled=not args.json) as progress:
            report = track_frames(
                args.project,
                [frames for frames, _ in opened],
                fps=fps,
                focal_px=args.focal,
                cameras=given,
                calibrate_frame=args.calibrate,
                options=options,
                progress=progress,
            )
    write_take(args.output, report)
    if args.side_by_side:
        from facesynth.animation import write_animation
        from facesynth.project.track import side_by_side

        again = [read_frames(v)[0] for v in (args.frames, *args.views)]
        write_animation(args.side_by_side, side_by_side(args.project, report, again), fps)
    n = len(report.rms_px)
    doc = {
        "format": "facesynth/track-report@1",
        "output": str(args.output),
        "side_by_side": args.side_by_side,
        "frames": n,
        "views": len(report.cameras),
        "fps": fps,
        "lost_frames": list(report.lost),
        "rms_px_median": None if n == len(report.lost) else round(float(np.nanmedian(report.rms_px)), 3),
        "view_rms_px_median": [
            None
            if np.isnan(report.view_rms_px[:, v]).all()
            else round(float(np.nanmedian(report.view_rms_px[:, v])), 3)
            for v in range(len(report.cameras))
        ],
        "ms_per_frame_detect": round(1000 * report.seconds_detect / n, 2),
        "ms_per_frame_solve": round(1000 * report.seconds_solve / n, 2),
    }
    if args.json:
        print_report(doc)
        return 0
    print(
        f"tracked {n} frames ({len(report.lost)} without a face) -> {args.output}: marks within "
        f"{doc['rms_px_median']} px (median); {doc['ms_per_frame_detect']} ms a frame finding them, "
        f"{doc['ms_per_frame_solve']} ms solving"
    )
    return 0


def register_export(sub: Subcommands) -> None:
    exp = sub.add_parser(
        "export", help="write the subject as glTF 2.0 (.glb, .gltf) or OpenUSD (.usdz, .usda, .usdc)"
    )
    exp.add_argument("project", help="the project folder, with its subject built")
    exp.add_argument(
        "-o",
        "--output",
        required=True,
        help="file to write: NAME.glb (binary glTF), NAME.gltf (JSON + NAME.bin), NAME.usdz (USD "
        "package), NAME.usda or NAME.usdc (USD text or binary, textures in NAME_textures/)",
    )
    exp.add_argument(
        "--timeline",
        help="timeline@1 file to include as an animation: its blends as morph weights, its head pose "
        "and gaze as the head's and eyes' joints",
    )
    exp.add_argument("--fps", type=float, help="animation samples per second (default: the timeline's)")
    exp.add_argument(
        "--obj-dir",
        help="also write each expression's OBJ + MTL + PNG textures into this folder (one per expression; "
        "the subject's shapes, aligned to the neutral as in the GLB)",
    )
    exp.add_argument(
        "--no-variants",
        dest="variants",
        action="store_false",
        help="glTF only: write the neutral's textures only (default: every expression's textures as a "
        "KHR_materials_variants material variant named after it; a USD file always has its "
        "expression variant set)",
    )
    exp.add_argument(
        "--take",
        help="glTF only: a Live Link Face CSV take played by the rig's ARKit-named morph targets "
        "and, for its head yaw/pitch/roll, the head joint (the animation; needs facesynth rig; not "
        "with --timeline)",
    )
    exp.add_argument(
        "--take-fps",
        type=float,
        default=60.0,
        help="the frame rate the take was recorded at (its timecodes count frames; default 60)",
    )
    exp.add_argument(
        "--no-rig",
        dest="rig",
        action="store_false",
        help="glTF only: leave out the person's rig (default: when facesynth rig made one, its 52 "
        "ARKit-named shapes are morph targets after the expressions')",
    )
    exp.add_argument(
        "--units",
        choices=sorted(UNIT_SCALE),
        default="m",
        help="units of the --obj-dir meshes (default m, as Blender and game engines expect; the GLB is "
        "always in metres, as glTF says)",
    )
    exp.add_argument("--json", action="store_true", help="print one JSON report of what was written")
    exp.set_defaults(func=_cmd_export)


def _cmd_self_calibrate(args: argparse.Namespace) -> int:
    from facesynth.lens import save_calibration
    from facesynth.project import build_project, self_calibrate, set_calibration

    report = build_project(
        args.project, until="pose", only=args.expression or None, progress=sys.stderr.isatty()
    )
    if report.failed:
        for name, why in report.failed.items():
            print(f"{name}: {why}")
        return 2
    found = self_calibrate(args.project, expressions=args.expression or None)
    for name, intr in found.calibration.cameras.items():
        std = found.focal_std.get(name)
        print(
            f"{name:>10}: f={intr.f:8.1f} px"
            + (f" +- {100 * std:.1f} %" if std is not None else "")
            + f" (pose stage: {found.start_focal_px[name]:.1f})  k1={intr.distortion[0]:+.3f}"
        )
    print(
        f"from {sum(found.tracks.values())} feature tracks in {len(found.tracks)} expression(s), "
        f"RMS {found.calibration.rms_px:.2f} px"
    )
    if args.output:
        save_calibration(args.output, found.calibration)
        print(f"wrote {args.output}")
    if args.apply:
        set_calibration(args.project, found.calibration)
        print(f"{args.project}: uses it now; the next facesynth build runs every stage again")
    return 0


def register_calibrate(sub: Subcommands) -> None:
    cal = sub.add_parser("calibrate", help="calibrate cameras from checkerboard frames (OpenCV)")
    cal.add_argument("folders", nargs="+", help="one folder of frames per camera (named after the camera)")
    cal.add_argument("-o", "--output", required=True, help="facesynth/calibration@1 file to write")
    cal.add_argument("--pattern", help="inner corners COLSxROWS (default: try common boards)")
    cal.add_argument("--square", type=float, default=1.0, help="square side (default 1.0)")
    cal.set_defaults(func=_cmd_calibrate)
    selfcal = sub.add_parser(
        "self-calibrate",
        help="estimate the cameras' focal lengths and lens distortion from a project's own photographs",
        description=(
            "Runs the build up to the pose stage, then estimates each camera's (by photograph name) "
            "focal length and radial distortion k1 from feature tracks over every expression (one rig "
            "with settings.camera_model fixed-rig). Without a checkerboard, a lens's barrel distortion "
            "otherwise lengthens the recovered focal lengths."
        ),
    )
    selfcal.add_argument("project", help="the project folder")
    selfcal.add_argument("-o", "--output", help="also write the facesynth/calibration@1 file here")
    selfcal.add_argument(
        "--apply", action="store_true", help="make the project use it (every stage then runs again)"
    )
    selfcal.add_argument(
        "--expression", action="append", help="calibrate from this expression only (repeatable; default all)"
    )
    selfcal.set_defaults(func=_cmd_self_calibrate)
