"""facesynth studio in a real browser (Debian's Chromium, headless, software WebGL) on a project
built from the real UTwente photographs: move a point and see it move, run a fit and see the
wireframe follow, paint a stroke and see the weights change through the API, add two keyframes
and play, export. Screenshots go to ``artifacts/studio/``."""

from __future__ import annotations

import io
import json
import math
import re
import struct
import wave
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx2
import numpy as np
import pytest

from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.project.rig import rig_project
from tests.studio.browser import AUTH, CHROMIUM, CHROMIUM_ARGS, TOKEN, require_browser, serve

pytestmark = [pytest.mark.slow, pytest.mark.browser]

UT = data_root() / "data" / "utwente-3cam" / "subject1"
VIEWS = ("left", "middle", "right")
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "studio"
JOB_TIMEOUT_MS = 300_000
# A mark dragged this far (image pixels) must move the refitted face's wireframe visibly.
MIN_OVERLAY_SHIFT_PX = 0.5
# Mean colour difference between one photograph's face texture and the blended one, where that
# photograph's weight is high (same colour corrections; what is left is view-dependent detail).
MAX_VIEW_TEXTURE_DIFF = 0.06


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("studio") / "subject1"
    # Smaller textures and no stereo refinement keep the build short; the studio is what is tested.
    init_project(root, subject="subject1", settings=BuildSettings(texture_size=512, stereo_points=0))
    for expression in ("neutral", "smile"):
        add_photos(root, expression, [UT / expression / f"{v}.jpg" for v in VIEWS])
    report = build_project(root)
    assert not report.failed, report.failed
    return root


@pytest.fixture(scope="module")
def url(project: Path) -> Iterator[str]:
    with serve(project) as address:
        yield address


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    require_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    pg = browser.new_page(viewport={"width": 1500, "height": 900})
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    pg.close()
    assert not errors, f"errors in the page: {errors}"


def _open(page: Any, url: str, tab: str) -> None:
    page.goto(f"{url}?token={TOKEN}#{tab}")
    page.wait_for_function(f"document.body.dataset.ready === '{tab}'", timeout=120_000)


def _shot(page: Any, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def _canvas_not_blank(page: Any, selector: str) -> float:
    """Standard deviation of a canvas's pixels (a blank canvas has 0)."""
    from PIL import Image

    png = page.locator(selector).screenshot()
    a = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float64)
    return float(a.std())


def test_annotate_move_a_point_then_fit(page: Any, url: str, project: Path) -> None:
    _open(page, url, "annotate")
    page.wait_for_function(
        "window.studio.annotate.panels.length === 3 && "
        "window.studio.annotate.panels.every("
        "p => p.segments && p.segments.length > 1000 && p.marks.length > 20)",
        timeout=60_000,
    )
    assert _canvas_not_blank(page, ".photo[data-view=middle] canvas") > 10
    # The person masks the texture stage cut are drawn as pink outlines over the photographs.
    page.wait_for_function(
        "window.studio.annotate.panels.every(p => p.maskSegments && p.maskSegments.length > 100)",
        timeout=30_000,
    )
    from PIL import Image

    shot = page.locator(".photo[data-view=middle] canvas").screenshot()
    rgb = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), dtype=np.float64)
    pink = (rgb[..., 0] > 180) & (rgb[..., 1] < 140) & (rgb[..., 2] > 140)
    assert pink.sum() > 200
    _shot(page, "annotate")
    mark = page.evaluate(
        """() => {
          const p = window.studio.annotate.panels.find(p => p.view === 'middle');
          const m = p.marks.find(m => m.use === 'pose' && m.label === 'ibug33');
          const r = p.canvas.getBoundingClientRect();
          const [sx, sy] = p.toScreen(m.xy[0], m.xy[1]);
          return {x: r.left + sx, y: r.top + sy, vertex: m.vertex, xy: m.xy, scale: p.scale,
                  segments: Array.from(p.segments)};
        }"""
    )
    dx_screen = 25 * mark["scale"]  # 25 image pixels
    page.mouse.move(mark["x"], mark["y"])
    page.mouse.down()
    page.mouse.move(mark["x"] + dx_screen / 2, mark["y"], steps=4)
    page.mouse.move(mark["x"] + dx_screen, mark["y"], steps=4)
    page.mouse.up()

    path = project / "expressions" / "neutral" / "annotations.json"

    def saved_x() -> float:
        doc = json.loads(path.read_text())
        return next(p["at"]["middle"][0] for p in doc["points"] if p["vertex"] == mark["vertex"])

    page.wait_for_function(
        f"window.studio.annotate.panels.find(p => p.view === 'middle').marks"
        f".find(m => m.vertex === {mark['vertex']}).xy[0] > {mark['xy'][0] + 20}",
        timeout=10_000,
    )
    assert saved_x() == pytest.approx(mark["xy"][0] + 25, abs=1.0)  # saved at once, no save button
    _shot(page, "annotate_moved_point")

    page.click("button[data-stage=fit]")
    page.wait_for_function(
        "/(done|failed) in [0-9.]+ s/.test(document.querySelector('#view-annotate .log').textContent)",
        timeout=JOB_TIMEOUT_MS,
    )
    log = page.inner_text("#view-annotate .log")
    assert re.search(r"done in [0-9.]+ s", log), log
    assert "pose" in log
    assert "fit" in log
    page.wait_for_function(
        "window.studio.annotate.panels.find(p => p.view === 'middle').segments !== null", timeout=10_000
    )
    after = page.evaluate("Array.from(window.studio.annotate.panels.find(p => p.view === 'middle').segments)")
    # The wireframe follows the refit: its edges moved (and the set facing the camera may change).
    before_a, after_a = np.asarray(mark["segments"]).reshape(-1, 4), np.asarray(after).reshape(-1, 4)
    shift = np.abs(np.median(after_a, axis=0) - np.median(before_a, axis=0)).max()
    assert before_a.shape != after_a.shape or np.abs(after_a - before_a).max() > MIN_OVERLAY_SHIFT_PX
    assert shift < 20  # still the same face where it was: a refit, not a jump
    assert saved_x() == pytest.approx(mark["xy"][0] + 25, abs=1.0)  # the build kept the hand edit
    _shot(page, "annotate_after_fit")


def test_annotate_draw_a_curve_then_undo_and_redo(page: Any, url: str, project: Path) -> None:
    _open(page, url, "annotate")
    page.wait_for_function("window.studio.annotate.panels.length === 3", timeout=60_000)
    path = project / "expressions" / "neutral" / "annotations.json"

    def curves() -> list[dict[str, Any]]:
        return json.loads(path.read_text()).get("curves", [])

    assert curves() == []
    page.select_option("#polyline-select", "right_eyebrow")
    page.click("#curve-mode")
    for x, y in ((330.0, 330.0), (360.0, 318.0), (395.0, 322.0)):  # image pixels, middle photo
        sx, sy = page.evaluate(
            f"(() => {{ const p = window.studio.annotate.panels.find(p => p.view === 'middle');"
            f" const r = p.canvas.getBoundingClientRect(); const [a, b] = p.toScreen({x}, {y});"
            f" return [r.left + a, r.top + b]; }})()"
        )
        page.mouse.click(sx, sy)
    page.click("#finish-curve")
    page.wait_for_timeout(500)
    drawn = curves()
    assert [c["polyline"] for c in drawn] == ["right_eyebrow"]
    np.testing.assert_allclose(drawn[0]["at"]["middle"], [[330, 330], [360, 318], [395, 322]], atol=1.0)
    _shot(page, "annotate_curve")
    page.click("#undo")
    page.wait_for_timeout(500)
    assert curves() == []
    page.click("#redo")
    page.wait_for_timeout(500)
    assert [c["polyline"] for c in curves()] == ["right_eyebrow"]
    # Place a point: choose a landmark the left photograph has no mark of (a jaw point, marked in
    # the frontal view only), click the left photograph.
    doc = json.loads(path.read_text())
    jaw = next(p for p in doc["points"] if p.get("label") == "ibug3")
    assert "left" not in jaw["at"]
    page.select_option("#landmark-select", str(jaw["vertex"]))
    sx, sy = page.evaluate(
        "(() => { const p = window.studio.annotate.panels.find(p => p.view === 'left');"
        " const r = p.canvas.getBoundingClientRect(); const [a, b] = p.toScreen(150, 650);"
        " return [r.left + a, r.top + b]; })()"
    )
    page.mouse.click(sx, sy)
    page.wait_for_timeout(500)
    placed = next(p for p in json.loads(path.read_text())["points"] if p["vertex"] == jaw["vertex"])
    np.testing.assert_allclose(placed["at"]["left"], [150, 650], atol=1.0)
    assert placed["at"]["middle"] == jaw["at"]["middle"]  # the other views' marks kept


def test_gallery_shows_rendered_expressions(page: Any, url: str) -> None:
    _open(page, url, "gallery")
    page.wait_for_function(
        "Array.from(document.querySelectorAll('.gallery-grid img'))"
        ".filter(i => i.complete && i.naturalWidth > 0).length === 2",
        timeout=60_000,
    )
    assert page.locator(".gallery-grid .card").count() == 2
    assert _canvas_not_blank(page, ".gallery-grid .card[data-expression=smile] img") > 10
    _shot(page, "gallery")


def test_view_textures_agree_with_the_blended_texture(project: Path) -> None:
    """Each photograph's own face texture (view-dependent rendering, §3.3) matches the blended
    view-independent one where that photograph sees the face well."""
    from PIL import Image

    from facesynth.images import load_image
    from facesynth.project.view_textures import expression_view_textures

    vt = expression_view_textures(project, "neutral", size=256)
    assert vt.views == VIEWS
    with Image.open(vt.image) as im:
        tiles = np.asarray(im, dtype=np.float64) / 255.0
    assert tiles.shape == (256, 3 * 256, 4)
    blended = np.asarray(load_image(project / "expressions" / "neutral" / "texture.png"))
    small = np.asarray(Image.fromarray((blended * 255).astype(np.uint8)).resize((256, 256))) / 255.0
    for k, view in enumerate(VIEWS):
        tile = tiles[:, 256 * k : 256 * (k + 1)]
        good = tile[:, :, 3] > 0.5
        assert good.mean() > 0.15, view  # the photograph sees a good part of the face
        err = np.abs(tile[good, :3] - small[good, :3]).mean()
        assert err < MAX_VIEW_TEXTURE_DIFF, (view, err)
    left, middle, right = (np.asarray(d) for d in vt.directions)
    assert left[0] < middle[0] < right[0]  # the cameras' order around the head
    again = expression_view_textures(project, "neutral", size=256)
    assert again.image.stat().st_mtime_ns == vt.image.stat().st_mtime_ns  # cached


def test_design_sliders_and_a_painted_stroke(page: Any, url: str, project: Path) -> None:
    _open(page, url, "design")
    assert _canvas_not_blank(page, "#design-gl canvas") > 10
    assert page.evaluate("window.studio.renderer.viewDependent")  # the photographs' own textures
    # A global slider: the smile at 0.6, saved and turned into weights by the server.
    page.locator("input[data-expression=smile]").fill("0.6")
    page.wait_for_function(
        "(() => { const r = window.studio.renderer; const e = r.names.indexOf('smile');"
        " return Math.abs(r.weights[e * r.V] - 0.6) < 1e-6; })()",
        timeout=10_000,
    )
    _shot(page, "design_global")
    # Regional: the smile in the lower-left face only.
    page.click("button[data-mode=regional]")
    page.click("button[data-region=lower_face_left]")
    page.locator("input[data-expression=smile]").fill("1")
    page.wait_for_timeout(500)
    design = httpx2.get(f"{url}api/design", headers=AUTH).json()
    assert design["mode"] == "regional"
    assert design["regional"]["lower_face_left"]["smile"] == 1.0
    _shot(page, "design_regional")
    # Paint: a stroke of the smile across the mouth.
    page.click("button[data-mode=paint]")
    page.click("button[data-brush=smile]")
    page.locator("#brush-radius").fill("2")
    box = page.locator("#design-gl canvas").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] * 0.62
    page.mouse.move(cx - 60, cy)
    page.mouse.down()
    for i in range(16):
        page.mouse.move(cx - 60 + 8 * i, cy, steps=2)
    page.mouse.up()
    page.wait_for_function("window.studio.design.strokes >= 3", timeout=20_000)
    page.wait_for_timeout(500)
    r = httpx2.get(f"{url}api/design/weights", headers=AUTH)
    names = json.loads(r.headers["x-expressions"])
    W = np.frombuffer(r.content, dtype="<f4").reshape(len(names), -1)
    smile = W[names.index("smile")]
    assert smile.max() > 0.5  # painted in
    assert 0 < np.count_nonzero(smile > 0.01) < 0.2 * W.shape[1]  # only where the brush went
    np.testing.assert_allclose(W.sum(axis=0), 1.0, atol=1e-5)
    assert (project / "design_paint.npz").is_file()
    shown = page.evaluate(
        "(() => { const r = window.studio.renderer; const e = r.names.indexOf('smile');"
        " return Array.from(r.weights.slice(e * r.V, (e + 1) * r.V)); })()"
    )
    np.testing.assert_allclose(np.asarray(shown), smile, atol=1e-6)  # the view shows what was saved
    _shot(page, "design_painted")


def test_design_rig_sliders_pose_the_persons_rig(page: Any, url: str, project: Path) -> None:
    """The rig mode's 52 ARKit sliders: the jaw opened on one, drawn as the server posed it.
    (The annotate tests refit the neutral before this, which makes the rig stale: the rig
    mode is offered again once the rig is made again.)"""
    if not (project / "rig").exists():
        _open(page, url, "design")
        assert page.locator("button[data-mode=rig]").count() == 0  # no rig: no rig mode
    rig_project(project)
    _open(page, url, "design")
    page.click("button[data-mode=rig]")
    assert page.locator("input[data-arkit]").count() == 52
    page.wait_for_function("window.studio.design.poses >= 1", timeout=20_000)
    page.wait_for_timeout(300)
    still = _canvas_png(page)
    page.locator("input[data-arkit=jawOpen]").fill("1")
    page.wait_for_function("window.studio.design.poses >= 2 && window.studio.renderer.posed", timeout=20_000)
    page.wait_for_timeout(500)
    design = httpx2.get(f"{url}api/design", headers=AUTH).json()
    assert design["mode"] == "rig"
    assert design["rig"] == {"jawOpen": 1.0}
    r = httpx2.get(f"{url}api/design/positions", headers=AUTH)
    served = np.frombuffer(r.content, dtype="<f4").reshape(-1, 3)
    drawn = np.asarray(page.evaluate("Array.from(window.studio.renderer.blended)")).reshape(-1, 3)
    np.testing.assert_allclose(drawn, served, atol=1e-5)  # the view draws the server's pose
    opened = _canvas_png(page)
    assert np.mean(np.abs(opened - still)) > 0.5  # grey levels: the mouth opened on screen
    _shot(page, "design_rig_jaw_open")
    page.click("button[data-mode=global]")
    page.wait_for_function("!window.studio.renderer.posed", timeout=20_000)


def test_a_take_plays_on_the_persons_rig_in_the_timeline(page: Any, url: str, project: Path) -> None:
    """A take's timeline (what facesynth track -o PROJECT/timeline.json writes) in the
    timeline view: the browser poses the rig from its shapes as the server samples the take."""
    from facesynth.rig import load_rig

    rig_project(project)  # current whatever the tests before did to the neutral
    path = project / "timeline.json"
    saved = path.read_bytes() if path.is_file() else None
    take = {
        "format": "facesynth/timeline@1",
        "duration": 1.0,
        "fps": 10,
        "tracks": {"rig": [{"time": 0.0, "value": {}}, {"time": 1.0, "value": {"jawOpen": 1.0}}]},
    }
    path.write_text(json.dumps(take))
    try:
        _open(page, url, "timeline")
        page.evaluate("window.studio.timeline.seek(1.0)")
        page.wait_for_function("window.studio.renderer.posed", timeout=30_000)
        page.wait_for_timeout(500)
        rig = load_rig(project / "rig")
        want = rig.vertices({"jawOpen": 1.0})
        drawn = np.asarray(page.evaluate("Array.from(window.studio.renderer.blended)")).reshape(-1, 3)
        np.testing.assert_allclose(drawn, want, atol=2e-3)  # cm: the shapes' floor, float32
        _shot(page, "timeline_take_on_the_rig")
    finally:
        if saved is None:
            path.unlink()
        else:
            path.write_bytes(saved)


def _canvas_png(page: Any) -> np.ndarray:
    from PIL import Image

    png = page.locator("#design-gl canvas").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float64)


def _wav(seconds: float = 3.0, rate: int = 16000) -> bytes:
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        n = int(seconds * rate)
        env = [abs(math.sin(math.pi * 2 * i / n)) for i in range(n)]
        w.writeframes(
            b"".join(
                struct.pack("<h", int(12000 * env[i] * math.sin(2 * math.pi * 220 * i / rate)))
                for i in range(n)
            )
        )
    return buf.getvalue()


def test_timeline_keyframes_playback_and_export(page: Any, url: str, project: Path) -> None:
    _open(page, url, "timeline")
    tracks = page.locator("#tracks canvas").bounding_box()
    header, ruler, row = 80, 22, 46
    width = tracks["width"] - header - 10

    def x_at(t: float, duration: float = 5.0) -> float:
        return header + t / duration * width

    # Two keyframes: the neutral (double-click on the blend track) and the smile (dragged from the strip).
    page.mouse.dblclick(tracks["x"] + x_at(0.0) + 1, tracks["y"] + ruler + row / 2)
    page.wait_for_function("(window.studio.timeline.doc.tracks.blend || []).length === 1", timeout=10_000)
    page.drag_and_drop(
        ".strip .card[data-expression=smile]", "#tracks",
        target_position={"x": x_at(2.0), "y": ruler + row / 2},
    )  # fmt: skip
    page.wait_for_function("(window.studio.timeline.doc.tracks.blend || []).length === 2", timeout=10_000)
    page.wait_for_timeout(300)
    saved = httpx2.get(f"{url}api/timeline", headers=AUTH).json()
    keys = saved["tracks"]["blend"]
    assert len(keys) == 2
    assert keys[1]["value"] == {"smile": 1.0}
    assert keys[1]["time"] == pytest.approx(2.0, abs=0.1)
    # The timing into the smile key (selected): drag the first control point of its Bezier curve.
    bezier = page.locator("#bezier").bounding_box()
    assert bezier is not None
    margin, side = 20, 120  # the editor's drawing: the unit square inset by 20 px, 120 px wide
    page.mouse.move(bezier["x"] + margin + 0.42 * side, bezier["y"] + 160 - margin)
    page.mouse.down()
    page.mouse.move(bezier["x"] + margin + 0.1 * side, bezier["y"] + 160 - margin - 0.8 * side, steps=5)
    page.mouse.up()
    page.wait_for_timeout(500)
    easing = httpx2.get(f"{url}api/timeline", headers=AUTH).json()["tracks"]["blend"][1]["easing"]
    np.testing.assert_allclose(easing[:2], [0.1, 0.8], atol=0.02)
    np.testing.assert_allclose(easing[2:], [0.58, 1.0], atol=1e-9)
    # An audio track for synchronisation: its waveform is drawn on the audio row.
    wav = project.parent / "voice.wav"
    wav.write_bytes(_wav())
    page.set_input_files("#audio-file", str(wav))
    page.wait_for_function("window.studio.timeline.audio !== null", timeout=20_000)
    # Play: frames advance on the real-time view.
    before = page.evaluate("window.studio.renderer.frames.length")
    page.click("#play")
    page.wait_for_function("window.studio.timeline.playedFrames > 20", timeout=30_000)
    page.wait_for_function("window.studio.timeline.time > 1.0", timeout=30_000)
    assert page.evaluate("window.studio.renderer.frames.length") > before + 10
    _shot(page, "timeline_playing")
    page.click("#play")  # pause
    # Exports run on the server; their links appear when done.
    page.click("#export-glb")
    page.wait_for_selector("#download-glb", timeout=JOB_TIMEOUT_MS)
    r = httpx2.get(f"{url}api/exports/subject.glb", headers=AUTH)
    assert r.status_code == 200
    assert r.content[:4] == b"glTF"
    page.click("#export-video")
    page.wait_for_selector("#download-video", timeout=JOB_TIMEOUT_MS)
    video = project / "exports" / "animation.mp4"
    assert video.is_file()
    assert video.stat().st_size > 10_000
    _shot(page, "timeline_exported")


def test_gallery_drop_onto_the_design_view(page: Any, url: str) -> None:
    _open(page, url, "design")
    page.click("button[data-mode=global]")
    page.drag_and_drop(".strip .card[data-expression=smile]", "#design-gl")
    page.wait_for_function(
        "(() => { const r = window.studio.renderer; const e = r.names.indexOf('smile');"
        " return r.weights[e * r.V] === 1; })()",
        timeout=10_000,
    )
    assert httpx2.get(f"{url}api/design", headers=AUTH).json()["global"] == {"smile": 1.0}


def test_photos_added_from_the_browser(page: Any, url: str, project: Path, tmp_path: Path) -> None:
    _open(page, url, "annotate")
    page.fill("#upload-expression", "surprise")
    page.set_input_files(
        "#upload-photos", [str(UT / "neutral" / "left.jpg"), str(UT / "neutral" / "right.jpg")]
    )
    page.click("#upload")
    page.wait_for_function("document.querySelectorAll('.photo').length === 2", timeout=20_000)
    doc = json.loads((project / "project.json").read_text())
    assert list(doc["expressions"]["surprise"]["photos"]) == ["left", "right"]
    # Not a photograph: refused with a message, nothing added.
    fake = tmp_path / "notes.jpg"
    fake.write_bytes(b"these are not pixels")
    page.fill("#upload-expression", "broken")
    page.set_input_files("#upload-photos", str(fake))
    page.click("#upload")
    page.wait_for_function("document.getElementById('toast').style.display === 'block'", timeout=10_000)
    assert "broken" not in json.loads((project / "project.json").read_text())["expressions"]
