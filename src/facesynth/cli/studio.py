"""``facesynth studio``: the project served to the studio (web API and front end)."""

from __future__ import annotations

import argparse

from facesynth.cli.common import Subcommands
from facesynth.errors import InputError

__all__ = ["register_studio"]


def _cmd_studio(args: argparse.Namespace) -> int:
    import ipaddress
    import socket
    import webbrowser

    import uvicorn

    from facesynth.studio import create_app

    try:
        loopback = ipaddress.ip_address(args.host).is_loopback
    except ValueError:
        loopback = args.host == "localhost"
    if not loopback and not args.allow_remote:
        raise InputError(f"--host {args.host}: not this computer; add --allow-remote to serve other machines")
    app = create_app(args.project, allow_remote=args.allow_remote)
    port = args.port
    if port == 0:  # a free port, chosen by the system
        with socket.socket() as s:
            s.bind((args.host, 0))
            port = int(s.getsockname()[1])
    # The token is the key to the user's photographs: only the page opened at this address (and
    # whoever is shown it) can use the studio (facesynth.studio.trust).
    url = f"http://{args.host}:{port}/?token={app.state.token}"
    print(f"facesynth studio: serving {args.project} at {url} (Ctrl-C to stop)", flush=True)
    if not args.no_browser:
        webbrowser.open(url)
    uvicorn.run(app, host=args.host, port=port, log_level="warning")
    return 0


def register_studio(sub: Subcommands) -> None:
    studio = sub.add_parser(
        "studio", help="serve the project to the studio (a local web API and its front end)"
    )
    studio.add_argument("project", help="the project folder to serve")
    studio.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default: this computer only)"
    )
    studio.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    studio.add_argument("--no-browser", action="store_true", help="do not open a browser")
    studio.add_argument("--allow-remote", action="store_true", help="serve clients on other machines too")
    studio.set_defaults(func=_cmd_studio)
