"""The GLB in three.js (the version the studio ships), in Debian's Chromium with software WebGL:
GLTFLoader reads the material variants, facesynth-gltf.js selects them and blends expressions
with their textures, and what three.js draws matches facesynth's own render from the same
camera (issue 15); the personal rig's GLB, its 52 ARKit morph targets played by an AnimationMixer (issue
16). Pictures go to ``artifacts/gltf_three_*.png``."""

from __future__ import annotations

import base64
import functools
import http.server
import shutil
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.export import write_glb
from facesynth.expression import (
    Subject,
    global_weights,
    render_blend,
    render_textured_blend,
    synthetic_subject,
)
from facesynth.images import save_image
from facesynth.render import TexturedMesh
from facesynth.render.turntable import turntable_camera
from facesynth.rig import ARKIT_NAMES, PersonalRig, arkit_weights_to_ict, build_rig
from facesynth.template import Template
from facesynth.texture.metrics import psnr
from tests.studio.browser import CHROMIUM, CHROMIUM_ARGS, require_browser

pytestmark = [pytest.mark.slow, pytest.mark.browser]

REPO = Path(__file__).resolve().parents[2]
THREE = REPO / "src" / "facesynth" / "studio" / "web" / "node_modules" / "three"
VIEWER = REPO / "src" / "facesynth" / "export" / "viewer" / "facesynth-gltf.js"
ARTIFACTS = REPO / "artifacts"
SIZE = 512
# three.js draws what facesynth draws (issue 15's target): the same geometry, UVs and textures;
# what differs is filtering (three.js mip-maps, facesynth supersamples) and 8-bit output.
MIN_FACE_PSNR_DB = 35.0

PAGE = """<!doctype html><html><head><link rel="icon" href="data:,"></head><body style="margin:0">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
"three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import * as fs from '/facesynth-gltf.js';
window.fs = fs;
window.THREE = THREE;
window.GLTFLoader = GLTFLoader;
// The scene of a loaded glTF drawn from a camera given as three.js matrices (column-major):
// the picture's RGBA bytes, base64.
window.draw = (root, size, view, proj) => {
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(size, size);
  renderer.setClearColor(0x000000, 1);
  const scene = new THREE.Scene();
  scene.add(root);
  scene.add(new THREE.AmbientLight(0xffffff, 3));
  const camera = new THREE.Camera();
  camera.matrixAutoUpdate = false;
  camera.matrixWorldAutoUpdate = false;
  camera.matrixWorldInverse.fromArray(view);
  camera.matrix.copy(camera.matrixWorldInverse).invert();
  camera.matrixWorld.copy(camera.matrix);
  camera.projectionMatrix.fromArray(proj);
  camera.projectionMatrixInverse.copy(camera.projectionMatrix).invert();
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  const px = new Uint8Array(size * size * 4);
  gl.readPixels(0, 0, size, size, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let s = '';
  for (let i = 0; i < px.length; i += 32768) s += String.fromCharCode(...px.subarray(i, i + 32768));
  renderer.dispose();
  return btoa(s);
};
window.gltf = await new GLTFLoader().loadAsync('/model.glb');
document.body.dataset.ready = 'yes';
</script></body></html>"""

RENDER = """async ([size, view, proj, weights, variant]) => {
  const THREE = window.THREE, gltf = window.gltf;
  if (variant) await window.fs.selectVariant(gltf, variant);
  else await window.fs.blendExpressions(gltf, weights, THREE);
  const picture = window.draw(gltf.scene, size, view, proj);
  const names = [];
  gltf.scene.traverse((o) => { if (o.isMesh) names.push(o.material.name); });
  return [picture, names];
}"""


# An open mouth (teeth and lips, edges of high contrast) costs the match a few dB: the two
# rasterisers' sub-pixel differences there (31.8 dB measured against 35+ for closed faces).
MIN_PLAYED_PSNR_DB = 30.0
# The personal rig's GLB (52 ARKit morph targets after the expressions', a take's weights as
# their animation) played by three.js's AnimationMixer at one of its sample times; the picture
# and each mesh's morph target names come back.
PLAY_RIG = """async ([size, view, proj, t]) => {
  const THREE = window.THREE;
  const gltf = await new window.GLTFLoader().loadAsync('/rig.glb');
  const mixer = new THREE.AnimationMixer(gltf.scene);
  mixer.clipAction(gltf.animations[0]).play();
  mixer.setTime(t);
  gltf.scene.updateMatrixWorld(true);
  const picture = window.draw(gltf.scene, size, view, proj);
  const targets = [];
  gltf.scene.traverse((o) => { if (o.isMesh) targets.push(Object.keys(o.morphTargetDictionary || {})); });
  return [picture, targets];
}"""
# The take written into the rig's GLB: ARKit weights at 10 samples a second.
TAKE_TIMES = np.linspace(0.0, 0.9, 10)
TAKE = {"jawOpen": np.linspace(0.0, 0.9, 10), "mouthSmileLeft": np.linspace(0.0, 0.6, 10)}


def _gl_matrices(camera: Camera, near: float = 0.05, far: float = 10.0) -> tuple[list[float], list[float]]:
    """three.js (column-major) view and projection matrices of an OpenCV camera, in metres."""
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    view = np.eye(4)
    view[:3, :3] = camera.R
    view[:3, 3] = camera.t * 0.01
    view = flip @ view
    W, H, f = camera.width, camera.height, camera.f
    proj = np.zeros((4, 4))
    proj[0, 0] = 2 * f / W
    proj[0, 2] = 1 - 2 * (camera.cx + 0.5) / W
    proj[1, 1] = 2 * f / H
    proj[1, 2] = 2 * (camera.cy + 0.5) / H - 1
    proj[2, 2] = -(far + near) / (far - near)
    proj[2, 3] = -2 * far * near / (far - near)
    proj[3, 2] = -1
    return view.T.ravel().tolist(), proj.T.ravel().tolist()


@pytest.fixture(scope="module")
def subject(template: Template) -> Subject:
    """The synthetic subject with "happy" wearing textures of its own (tinted)."""
    base = synthetic_subject(3, template=template, textures=True, texture_size=512)
    happy = base.expressions["happy"]
    tinted = {
        m: np.clip(t * np.float32(0.7) + np.float32([0.25, 0.05, 0.1]), 0, 1)
        for m, t in happy.textures.items()
    }
    exprs = dict(base.expressions)
    exprs["happy"] = replace(happy, textures={m: t.astype(np.float32) for m, t in tinted.items()})
    return Subject(base.name, exprs, base.neutral)


@pytest.fixture(scope="module")
def rig(subject: Subject, template: Template) -> PersonalRig:
    return build_rig(template, subject, correct=False).rig


@pytest.fixture(scope="module")
def site(
    tmp_path_factory: pytest.TempPathFactory, subject: Subject, template: Template, rig: PersonalRig
) -> Iterator[str]:
    root = tmp_path_factory.mktemp("three")
    write_glb(root / "model.glb", subject, template)
    write_glb(
        root / "rig.glb",
        subject,
        template,
        weights_over_time=(TAKE_TIMES, TAKE),
        extra_targets=rig.arkit_deltas(),
    )
    shutil.copy(VIEWER, root / "facesynth-gltf.js")
    (root / "three").symlink_to(THREE, target_is_directory=True)
    (root / "index.html").write_text(PAGE)
    handler = functools.partial(QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def page(site: str) -> Iterator[Any]:
    require_browser()
    assert (THREE / "build" / "three.module.js").is_file(), "run scripts/setup.sh (npm ci for the studio)"
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        pg = browser.new_page(viewport={"width": SIZE, "height": SIZE})
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        pg.goto(site)
        pg.wait_for_function("document.body.dataset.ready === 'yes'", timeout=120_000)
        yield pg
        browser.close()
        assert not errors, errors


def _three(
    page: Any, camera: Camera, weights: dict[str, float], variant: str = ""
) -> tuple[np.ndarray, list[str]]:
    view, proj = _gl_matrices(camera)
    data, names = page.evaluate(RENDER, [SIZE, view, proj, weights, variant])
    px = np.frombuffer(base64.b64decode(data), dtype=np.uint8).reshape(SIZE, SIZE, 4)
    return px[::-1, :, :3].astype(np.float64) / 255.0, names


@pytest.mark.parametrize("weights", [{"happy": 1.0}, {"happy": 0.5, "sad": 0.5}], ids=["happy", "happy+sad"])
def test_three_js_draws_the_blend_facesynth_draws(
    page: Any, subject: Subject, template: Template, weights: dict[str, float]
) -> None:
    neutral = subject.expressions[subject.neutral].vertices
    lo, hi = neutral.min(axis=0), neutral.max(axis=0)
    camera = turntable_camera(0.5 * (lo + hi), 0.25 * float(hi[1] - lo[1]), 20.0, 5.0, size=SIZE)
    ours = render_blend(
        camera, subject, global_weights(subject, weights), TexturedMesh.from_template(template, neutral)
    )
    theirs, _ = _three(page, camera, weights)
    face = (ours.sum(axis=2) > 0) & (theirs.sum(axis=2) > 0)
    assert face.mean() > 0.3
    tag = "_".join(weights)
    ARTIFACTS.mkdir(exist_ok=True)
    save_image(ARTIFACTS / f"gltf_three_{tag}.png", np.concatenate([ours, theirs], axis=1))
    score = psnr(theirs, ours, face)
    print(f"three.js vs facesynth, {tag}: {score:.1f} dB over the face")
    assert score >= MIN_FACE_PSNR_DB, f"{score:.1f} dB"


def test_a_variant_is_selected_by_its_expression_name(page: Any, subject: Subject) -> None:
    neutral = subject.expressions[subject.neutral].vertices
    lo, hi = neutral.min(axis=0), neutral.max(axis=0)
    camera = turntable_camera(0.5 * (lo + hi), 0.5 * float(hi[1] - lo[1]), 0.0, 0.0, size=SIZE)
    _, names = _three(page, camera, {}, variant="happy")
    assert "M_Face (happy)" in names
    _, names = _three(page, camera, {}, variant="neutral")
    assert "M_Face" in names
    assert not any("(happy)" in n for n in names)
    with pytest.raises(Exception, match="no expression"):
        page.evaluate("async () => window.fs.selectVariant(window.gltf, 'grin')")


def test_three_js_plays_the_rigs_52_arkit_shapes(
    page: Any, subject: Subject, template: Template, rig: PersonalRig
) -> None:
    """Every mesh of the rig's GLB has the 52 ARKit names as morph targets, and three.js's
    AnimationMixer, playing the take, draws what facesynth draws of the rig at that sample's
    weights (the neutral's textures: morph targets move the geometry only)."""
    neutral = subject.expressions[subject.neutral].vertices
    lo, hi = neutral.min(axis=0), neutral.max(axis=0)
    camera = turntable_camera(0.5 * (lo + hi), 0.25 * float(hi[1] - lo[1]), 20.0, 5.0, size=SIZE)
    k = 8
    view, proj = _gl_matrices(camera)
    data, targets = page.evaluate(PLAY_RIG, [SIZE, view, proj, float(TAKE_TIMES[k])])
    assert targets
    for names in targets:
        assert set(ARKIT_NAMES) <= set(names)
    px = np.frombuffer(base64.b64decode(data), dtype=np.uint8).reshape(SIZE, SIZE, 4)
    theirs = px[::-1, :, :3].astype(np.float64) / 255.0
    weights = arkit_weights_to_ict({n: float(w[k]) for n, w in TAKE.items()}, rig.names)
    shades = np.zeros(len(subject.names))
    shades[subject.index(subject.neutral)] = 1.0
    mesh = TexturedMesh.from_template(template, neutral)
    ours = render_textured_blend(camera, rig.vertices(weights), subject, shades, mesh)
    still = render_textured_blend(camera, rig.neutral, subject, shades, mesh)
    before = arkit_weights_to_ict({n: float(w[k - 1]) for n, w in TAKE.items()}, rig.names)
    earlier = render_textured_blend(camera, rig.vertices(before), subject, shades, mesh)
    face = (ours.sum(axis=2) > 0) & (theirs.sum(axis=2) > 0)
    ARTIFACTS.mkdir(exist_ok=True)
    save_image(ARTIFACTS / "gltf_three_rig_take.png", np.concatenate([ours, theirs], axis=1))
    score, moved, off = psnr(theirs, ours, face), psnr(theirs, still, face), psnr(theirs, earlier, face)
    print(
        f"three.js playing the rig's take vs facesynth: {score:.1f} dB (against the still face "
        f"{moved:.1f} dB, the sample before {off:.1f} dB)"
    )
    assert score >= MIN_PLAYED_PSNR_DB, f"{score:.1f} dB"
    # The shapes moved the face, by the weights of that sample and not the one before.
    assert moved < score - 5.0
    assert off < score - 1.0
