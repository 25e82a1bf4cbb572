"""The ``facesynth`` command: every command group's parser, and errors reported in one line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from facesynth.cli.batch import register_batch
from facesynth.cli.fit import register_fit
from facesynth.cli.pose import register_pose
from facesynth.cli.project import (
    register_add,
    register_build,
    register_calibrate,
    register_export,
    register_init,
    register_locate,
    register_remove,
    register_rig,
    register_track,
)
from facesynth.cli.studio import register_studio
from facesynth.cli.subject import register_animate, register_blend, register_demo_subject
from facesynth.cli.synthetic import register_demo, register_synth
from facesynth.cli.template import register_template
from facesynth.cli.texture import register_render, register_texture
from facesynth.errors import FacesynthError
from facesynth.oserrors import describe_os_error

__all__ = ["build_parser", "main"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("facesynth")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "(not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="facesynth",
        description="Textured 3D face models from photographs (Pighin et al., SIGGRAPH 1998).",
    )
    parser.add_argument("--version", action="version", version=f"facesynth {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    # In the order `facesynth --help` lists them.
    for register in (
        register_pose,
        register_fit,
        register_texture,
        register_render,
        register_demo_subject,
        register_blend,
        register_animate,
        register_synth,
        register_demo,
        register_init,
        register_add,
        register_remove,
        register_build,
        register_batch,
        register_locate,
        register_rig,
        register_track,
        register_export,
        register_studio,
        register_calibrate,
        register_template,
    ):
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FacesynthError as exc:
        return _failed(args, str(exc))
    except OSError as exc:  # disk full, read-only folder, a file where a folder should be
        return _failed(args, describe_os_error(exc))


def _failed(args: argparse.Namespace, message: str) -> int:
    """The one-line error on stderr; with ``--json`` also a JSON document on stdout, so that a
    script reading the report always gets one."""
    print(f"facesynth {args.command}: error: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        import json

        print(json.dumps({"format": "facesynth/error@1", "command": args.command, "error": message}))
    return 1
