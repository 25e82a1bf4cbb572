"""Frame time of the studio's real-time view (issue 7): while painting and while playing back a
blend of 8 expressions, in headless Chromium with software WebGL (SwiftShader), measured in the
page with ``performance.now()`` / ``requestAnimationFrame`` timestamps. Target: <= 33 ms.

The subject is synthetic (8 expressions in the template's topology, 1024-pixel textures per
material); the view renders every frame while measuring (``renderer.continuous``), so the figure
is the time between consecutive frames: JavaScript blending + WebGL drawing + compositing. The
reference, measured in the same run, is the library's CPU renderer (``render_blend``, numba) for
one frame of the same blend at 512 x 512. Chromium's flags are those of the browser tests
(``tests/studio/browser.py``: SwiftShader WebGL, software compositing); ``--chromium-arg`` adds more.

Run: ``.venv/bin/python benchmarks/studio_frame_time.py [--seconds 4] [--width 1500 --height 900]``
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.studio.browser import CHROMIUM, CHROMIUM_ARGS, TOKEN, require_browser, serve

from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.project import init_project
from facesynth.template import load_template

N_EXPRESSIONS = 8
TARGET_MS = 33.0
# rAF timestamps are vsync-aligned: a steady 30 frames/s reads 33.3-33.4 ms between frames.
TIMESTAMP_SLACK_MS = 0.5


def _intervals(frames: list[dict[str, float]], start: float, end: float) -> np.ndarray:
    t = np.array([f["t"] for f in frames if start <= f["t"] <= end])
    return np.diff(t)


def _report(name: str, frames: list[dict[str, float]], start: float, end: float, page: Any = None) -> None:
    d = _intervals(frames, start, end)
    state = ""
    if page is not None:
        detail, res, w, h = page.evaluate(
            "(() => { const r = window.studio.renderer;"
            " return [r.detail, r.resolution, r.canvas.width, r.canvas.height]; })()"
        )
        state = f" [level of detail {detail}, drawing {w} x {h} px ({res:.2f} of the view's pixels per axis)]"
    work = np.array([f["work"] for f in frames if start <= f["t"] <= end])
    if len(d) == 0:
        print(f"{name}: no frames")
        return
    print(
        f"{name}: {len(d) + 1} frames in {(end - start) / 1000:.1f} s; frame time mean {d.mean():.1f} ms, "
        f"median {np.median(d):.1f} ms, p95 {np.percentile(d, 95):.1f} ms, max {d.max():.1f} ms "
        f"(target {TARGET_MS:.0f} ms at p95: "
        f"{'met' if np.percentile(d, 95) <= TARGET_MS + TIMESTAMP_SLACK_MS else 'NOT met'}); "
        f"JS work per frame median {np.median(work):.1f} ms{state}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--width", type=int, default=1500)
    parser.add_argument("--height", type=int, default=900)
    parser.add_argument("--texture-size", type=int, default=1024)
    parser.add_argument(
        "--chromium-arg", action="append", default=[], help="extra Chromium flag (repeatable)"
    )
    args = parser.parse_args()
    require_browser()
    from playwright.sync_api import sync_playwright

    template = load_template()
    subject = synthetic_subject(
        N_EXPRESSIONS, template=template, textures=True, texture_size=args.texture_size
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "bench"
        init_project(root, subject="bench")
        save_subject(root / "subject", subject, template)
        names = subject.names
        keys = [
            {"time": float(i), "value": {n: 1.0} if n != subject.neutral else {}} for i, n in enumerate(names)
        ]
        keys.append({"time": float(len(names)), "value": {}})
        timeline = {"format": "facesynth/timeline@1", "duration": float(len(names)), "fps": 30, "tracks": {}}
        timeline["tracks"] = {
            "blend": keys,
            "pose": [
                {"time": 0.0, "value": {"rotation_deg": [-20, 0, 0], "translation": [0, 0, 0]}},
                {"time": float(len(names)), "value": {"rotation_deg": [20, 5, 0], "translation": [0, 0, 0]}},
            ],
        }
        (root / "timeline.json").write_text(json.dumps(timeline))
        with serve(root) as url, sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS + args.chromium_arg)
            page = browser.new_page(viewport={"width": args.width, "height": args.height})
            page.goto(f"{url}?token={TOKEN}#design")
            page.wait_for_function("document.body.dataset.ready === 'design'", timeout=120_000)
            size = page.evaluate(
                "[window.studio.renderer.canvas.width, window.studio.renderer.canvas.height]"
            )
            renderer = page.evaluate(
                "(() => { const gl = window.studio.renderer.renderer.getContext();"
                " const x = gl.getExtension('WEBGL_debug_renderer_info');"
                " return x ? gl.getParameter(x.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER); })()"
            )
            print(f"canvas {size[0]} x {size[1]} px, {N_EXPRESSIONS} expressions, WebGL renderer: {renderer}")
            page.evaluate("window.studio.renderer.continuous = true")

            # Painting: strokes of a 2 cm brush to and fro across the face for the given time.
            page.click("button[data-mode=paint]")
            page.click(f"button[data-brush={names[1]}]")
            box = page.locator("#design-gl canvas").bounding_box()
            assert box is not None, "the design view has no canvas"
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] * 0.55

            def sweep(press: bool) -> tuple[float, float]:
                page.mouse.move(cx - 80, cy)
                if press:
                    page.mouse.down()
                start = page.evaluate("performance.now()")
                t_end = time.time() + args.seconds
                i = 0
                while time.time() < t_end:  # a pointer at 60 events per second, as a mouse sends them
                    page.mouse.move(cx - 80 + (i % 40) * 4, cy + 10 * np.sin(i / 7), steps=1)
                    i += 1
                    time.sleep(max(0.0, 1 / 60 - 0.002))
                if press:
                    page.mouse.up()
                return start, page.evaluate("performance.now()")

            start, end = sweep(press=False)
            _report(
                "brush cursor moving (no stroke)", page.evaluate("window.studio.renderer.frames"), start, end
            )
            start, end = sweep(press=True)
            strokes = page.evaluate("window.studio.design.strokes")
            frames = page.evaluate("window.studio.renderer.frames")
            _report(
                f"painting, pointer driven over CDP ({strokes} stroke requests answered)", frames, start, end
            )
            # The same strokes from pointer events made in the page at 60 Hz: the app's own cost,
            # without the test driver's input injection (a Node process and CDP messages per event,
            # on the same 2 cores).
            before = page.evaluate("window.studio.design.strokes")
            start, end = page.evaluate(
                """([x0, y0, ms]) => new Promise((done) => {
                  const c = window.studio.renderer.canvas;
                  const ev = (type, x, y) => c.dispatchEvent(new PointerEvent(type,
                    {clientX: x, clientY: y, button: 0, buttons: 1, pointerId: 7, bubbles: true}));
                  const t0 = performance.now(); let i = 0;
                  ev('pointerdown', x0, y0);
                  const timer = setInterval(() => {
                    i++;
                    ev('pointermove', x0 + (i % 40) * 4, y0 + 10 * Math.sin(i / 7));
                    if (performance.now() - t0 > ms) {
                      clearInterval(timer); ev('pointerup', x0, y0); done([t0, performance.now()]);
                    }
                  }, 1000 / 60);
                })""",
                [cx - 80, cy, args.seconds * 1000],
            )
            strokes = page.evaluate("window.studio.design.strokes") - before
            frames = page.evaluate("window.studio.renderer.frames")
            _report(
                f"painting, pointer events made in the page ({strokes} stroke requests answered)",
                frames,
                start,
                end,
            )

            # Playback of the 8-expression timeline with a head turn.
            page.goto(f"{url}?token={TOKEN}#timeline")
            page.wait_for_function("document.body.dataset.ready === 'timeline'", timeout=120_000)
            page.evaluate("window.studio.renderer.continuous = true")
            page.click("#play")
            page.wait_for_function("window.studio.timeline.playedFrames > 5", timeout=30_000)
            start = page.evaluate("performance.now()")
            page.wait_for_timeout(args.seconds * 1000)
            end = page.evaluate("performance.now()")
            frames = page.evaluate("window.studio.renderer.frames")
            _report("playback of 8 expressions", frames, start, end, page)
            browser.close()

    from facesynth.animation import default_camera
    from facesynth.expression import render_blend, weight_column
    from facesynth.render import TexturedMesh

    mesh = TexturedMesh.from_template(template)
    cam = default_camera(subject, 512)
    col = weight_column(subject, dict.fromkeys(names[1:], 1.0 / N_EXPRESSIONS))
    render_blend(cam, subject, col, mesh, supersample=1)  # compile and pack
    t0 = time.perf_counter()
    reps = 5
    for _ in range(reps):
        render_blend(cam, subject, col, mesh, supersample=1)
    cpu_ms = (time.perf_counter() - t0) / reps * 1000
    print(f"reference: the library's CPU render_blend of the same blend at 512 x 512: {cpu_ms:.1f} ms")


if __name__ == "__main__":
    main()
