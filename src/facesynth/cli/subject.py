"""``facesynth demo-subject | blend | animate``: expressions blended (§4) and animated (§5, §6)."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from facesynth.cli.common import Subcommands, counted, done_of
from facesynth.errors import InputError

__all__ = ["register_animate", "register_blend", "register_demo_subject"]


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
    given = _parse_weights(args.weights)
    total = sum(given.values())
    if subject.neutral in given and abs(total - 1.0) > 1e-6:
        # The paper's blends are affine (§4): with the neutral named, the weights must add up.
        raise InputError(
            f"--weights: they sum to {total:g}; expected 1 (or leave {subject.neutral!r} out and it "
            "takes what the others leave)"
        )
    weights = weight_column(subject, given)
    neutral_share = float(weights[subject.index(subject.neutral)])
    if neutral_share < -1e-9:
        print(
            f"facesynth blend: note: the weights sum to {total:g}, so {subject.neutral!r} gets "
            f"{neutral_share:g}: an exaggerated blend (past the expressions)",
            file=sys.stderr,
        )
    image = render_blend(
        camera, subject, weights, TexturedMesh.from_template(template),
        gaze_deg=(args.gaze[0], args.gaze[1]), rigid_groups=dict(template.rigid_groups),
    )  # fmt: skip
    save_image(args.output, image)
    print(f"wrote {args.output}")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from facesynth.animation import load_animation_inputs, render_frames, write_animation
    from facesynth.template import load_template

    if args.workers is not None or args.scheduler is not None:
        return _animate_in_chunks(args)
    inputs = load_animation_inputs(args.timeline, args.subject, args.rig)
    timeline, subject, rig = inputs.timeline, inputs.subject, inputs.rig
    fps = args.fps or timeline.fps
    n = len(timeline.frame_times(fps))
    frames = render_frames(timeline, subject, load_template(), size=args.size, fps=fps, rig=rig)
    bar_off = not sys.stderr.isatty()  # no bar through a pipe (a log)
    with tqdm(total=n, desc="animate", unit="frame", file=sys.stderr, leave=False, disable=bar_off) as bar:

        def tick() -> None:
            bar.update()

        count = write_animation(args.output, frames, fps, progress=tick)
    print(f"wrote {args.output} ({count} frames at {fps:g} fps, {args.size}x{args.size})")
    return 0


def _animate_in_chunks(args: argparse.Namespace) -> int:
    """``animate`` on Dask: ranges of ``--chunk-frames`` frames rendered by the workers."""
    from facesynth.batch import connect, render_in_chunks

    with connect(workers=args.workers, scheduler=args.scheduler) as client, counted("animate") as bar:
        count = render_in_chunks(
            client, args.timeline, args.subject, args.output, size=args.size, fps=args.fps,
            rig=args.rig, chunk_frames=args.chunk_frames, progress=done_of(bar, "frames"),
        )  # fmt: skip
    print(f"wrote {args.output} ({count} frames, {args.size}x{args.size}, in ranges of {args.chunk_frames})")
    return 0


def register_demo_subject(sub: Subcommands) -> None:
    dsub = sub.add_parser("demo-subject", help="write a synthetic subject in the paper's eight expressions")
    dsub.add_argument("-o", "--output", required=True, help="folder to write the subject into")
    dsub.add_argument("--seed", type=int, default=0, help="random seed of the subject (default 0)")
    dsub.add_argument(
        "--texture-size", type=int, default=512, help="side of each texture, pixels (default 512)"
    )
    dsub.set_defaults(func=_cmd_demo_subject)


def register_blend(sub: Subcommands) -> None:
    blend = sub.add_parser("blend", help="render a blend of a subject's expressions (§4)")
    blend.add_argument("--subject", required=True, help="subject folder (see demo-subject)")
    blend.add_argument(
        "--weights", required=True, help="e.g. 'surprised=0.5,sad=0.5' (the neutral takes the rest)"
    )
    blend.add_argument("-o", "--output", required=True, help="PNG to write")
    blend.add_argument("--size", type=int, default=512, help="image side, pixels (default 512)")
    blend.add_argument("--azimuth", type=float, default=15.0, help="camera azimuth, degrees (default 15)")
    blend.add_argument("--elevation", type=float, default=5.0, help="camera elevation, degrees (default 5)")
    blend.add_argument(
        "--gaze",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("YAW", "PITCH"),
        help="turn the eyes by these angles, degrees (default 0 0)",
    )
    blend.set_defaults(func=_cmd_blend)


def register_animate(sub: Subcommands) -> None:
    anim = sub.add_parser(
        "animate", help="render a timeline with a subject (§5, §6) to MP4, GIF or PNG frames"
    )
    anim.add_argument("timeline", help="facesynth/timeline@1 file")
    anim.add_argument(
        "--subject", required=True, help="subject folder; any subject with the timeline's expressions"
    )
    anim.add_argument("-o", "--output", required=True, help="OUT.mp4, OUT.gif, or a folder for PNG frames")
    anim.add_argument("--size", type=int, default=512, help="frame side, pixels (default 512)")
    anim.add_argument("--fps", type=float, help="frame rate (default: the timeline's)")
    anim.add_argument(
        "--rig",
        help="the rig folder a timeline's rig track plays (default: the rig beside the subject, "
        "PROJECT/rig for PROJECT/subject)",
    )
    where = anim.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        help="render in frame ranges on a local Dask cluster of this many worker processes "
        "(pip install 'facesynth[dask]')",
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="render in frame ranges on a running Dask scheduler's workers"
    )
    anim.add_argument(
        "--chunk-frames",
        type=int,
        default=200,
        help="frames per task with --workers or --scheduler (default 200)",
    )
    anim.set_defaults(func=_cmd_animate)
