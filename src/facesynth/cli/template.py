"""``facesynth template fetch``: install the generic head (ICT-FaceKit) where facesynth finds it."""

from __future__ import annotations

import argparse
from pathlib import Path

from facesynth.cli.common import Subcommands

__all__ = ["register_template"]


def _cmd_fetch(args: argparse.Namespace) -> int:
    from facesynth.template.fetch import fetch_template

    done = fetch_template(args.source, to=Path(args.to) if args.to else None)
    print(f"facesynth template: ICT-FaceKit ({done.files} files, MIT licence beside them) in {done.folder}")
    return 0


def register_template(sub: Subcommands) -> None:
    tmpl = sub.add_parser("template", help="the generic head (ICT-FaceKit): fetch it")
    inner = tmpl.add_subparsers(dest="template_command", required=True, help="what to do")
    fetch = inner.add_parser("fetch", help="copy or download ICT-FaceKit to where facesynth finds it")
    fetch.add_argument(
        "--from",
        dest="source",
        help="a folder or archive (.zip, .tar.gz) of the ICT-FaceKit repository, or a URL "
        "(default: download the public repository)",
    )
    fetch.add_argument(
        "--to",
        help="folder to put it in (default, and where facesynth looks for it: "
        "$XDG_DATA_HOME/facesynth/ict-facekit, ~/.local/share/facesynth/ict-facekit without "
        "XDG_DATA_HOME; a copy elsewhere is not found)",
    )
    fetch.set_defaults(func=_cmd_fetch)
