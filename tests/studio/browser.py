"""Shared by the browser tests and the frame-time benchmark: the studio served on a free
loopback port in a background thread, and Debian's Chromium driven by Playwright."""

from __future__ import annotations

import shutil
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Software WebGL (SwiftShader) in headless Chromium: no GPU on these machines. The page itself is
# composited in software: compositing through SwiftShader too costs 15-30 ms a frame on 2 cores
# (benchmarks/studio_frame_time.py: playback median 50 -> 33 ms).
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--disable-gpu-compositing",
    "--autoplay-policy=no-user-gesture-required",
]
STATIC = Path(__file__).resolve().parents[2] / "src" / "facesynth" / "studio" / "static"
# The studio's token in these tests (facesynth.studio.trust): the page is opened at
# ``URL?token=TOKEN`` as the address ``facesynth studio`` prints, and the API is asked with it.
TOKEN = "browser-tests-token-0123456789"
AUTH = {"X-Facesynth-Token": TOKEN}


@contextmanager
def serve(project: Path) -> Iterator[str]:
    """The studio for ``project`` at ``http://127.0.0.1:PORT/`` while the block runs (its token
    is :data:`TOKEN`)."""
    import uvicorn

    from facesynth.studio import create_app

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    app = create_app(project, token=TOKEN)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    end = time.time() + 30
    while not server.started:
        if time.time() > end:
            raise RuntimeError("the studio server did not start")
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def require_browser() -> None:
    """Fail (not skip) when the setup is incomplete: CI must run these tests."""
    assert Path(CHROMIUM).is_file(), "Debian's chromium is needed (scripts/setup.sh installs it)"
    assert (STATIC / "index.html").is_file(), "the studio front end is not built (scripts/setup.sh)"
