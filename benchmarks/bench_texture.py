"""Rendering and texture timings (§3), with per-pixel Python references for the ratios.

* rasterizing the 26,719-vertex template at 1024² (target <= 50 ms);
* extracting a 2048² UV-atlas texture from 5 photographs of 1024² (the LPS scan's ground-truth
  renders; target <= 3 s), and the cylindrical map at 1024²;
* a view-dependent render at 1024² (target <= 100 ms; no supersampling, and with 2x2);
* registering 4 of those photographs, each turned by 0.6 degrees, to each other: each camera's
  least squares with its Jacobian in closed form against scipy's finite differences;
* per-pixel Python loops doing the same work on a small image, for the ratio per pixel.

Run: ``.venv/bin/python benchmarks/bench_texture.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from collections.abc import Callable
from functools import partial

import numpy as np

from _timing import median_seconds
from facesynth.camera import Camera
from facesynth.render import rasterize
from facesynth.rotation import view_rotation
from facesynth.synth.scan import lps_camera, lps_scene
from facesynth.template import load_template
from facesynth.texture import extract_atlas
from facesynth.texture.cylinder import extract_cylindrical
from facesynth.texture.view_dependent import ViewDependentRenderer


def median_s(fn: Callable[[], object], repeat: int = 5) -> float:
    return median_seconds(fn, repeat)


def python_raster(camera: Camera, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """A per-pixel, per-triangle Python z-buffer (the naive reference)."""
    xc = camera.to_camera_frame(vertices)
    xy = np.stack([camera.f * xc[:, 0] / xc[:, 2] + camera.cx, camera.f * xc[:, 1] / xc[:, 2] + camera.cy], 1)
    depth = np.full((camera.height, camera.width), np.inf)
    for a, b, c in triangles.tolist():
        (x0, y0), (x1, y1), (x2, y2) = xy[a], xy[b], xy[c]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0:
            continue
        for py in range(
            max(0, int(np.ceil(min(y0, y1, y2)))), min(camera.height - 1, int(max(y0, y1, y2))) + 1
        ):
            for px in range(
                max(0, int(np.ceil(min(x0, x1, x2)))), min(camera.width - 1, int(max(x0, x1, x2))) + 1
            ):
                l0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / area
                l1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / area
                l2 = 1 - l0 - l1
                if min(l0, l1, l2) >= 0:
                    z = 1 / (l0 / xc[a, 2] + l1 / xc[b, 2] + l2 / xc[c, 2])
                    depth[py, px] = min(depth[py, px], z)
    return depth


def python_view_dependent(renderer: ViewDependentRenderer, camera: Camera) -> np.ndarray:
    """The same per-pixel blend as :meth:`ViewDependentRenderer.render`, in Python loops."""
    from facesynth.texture.view_dependent import view_weights

    mesh = renderer.mesh
    frag = rasterize(camera, mesh.vertices, mesh.triangles)
    d = camera.centre - mesh.vertices.mean(axis=0)
    v = view_weights(d / np.linalg.norm(d), renderer._dirs, renderer.neighbours)
    out = np.zeros((camera.height, camera.width, 3))
    for y in range(camera.height):
        for x in range(camera.width):
            t = frag.triangle[y, x]
            if t < 0:
                continue
            b = frag.bary[y, x].astype(float)
            ids = mesh.triangles[t]
            p = b @ mesh.vertices[ids]
            n = b @ mesh.normals[ids]
            n /= np.linalg.norm(n)
            acc_w, acc_c = 0.0, np.zeros(3)
            for (photo, zbuf, feather), vk in zip(renderer._views, v, strict=True):
                if vk <= 0:
                    continue
                c = photo.camera
                xc = c.R @ p + c.t
                u, w = c.f * xc[0] / xc[2] + c.cx, c.f * xc[1] / xc[2] + c.cy
                iu, iw = int(np.floor(u + 0.5)), int(np.floor(w + 0.5))
                if not (0 <= iu < c.width and 0 <= iw < c.height) or xc[2] > zbuf[iw, iu] * 1.01:
                    continue
                to_cam = c.centre - p
                cos = float(n @ to_cam / np.linalg.norm(to_cam))
                weight = feather[iw, iu] * max(cos, 0.0) * vk
                x0, y0 = min(int(u), c.width - 2), min(int(w), c.height - 2)
                ax, ay = u - x0, w - y0
                img = photo.image
                col = (img[y0, x0] * (1 - ax) + img[y0, x0 + 1] * ax) * (1 - ay) + (
                    img[y0 + 1, x0] * (1 - ax) + img[y0 + 1, x0 + 1] * ax
                ) * ay
                acc_w += weight
                acc_c += weight * col
            if acc_w > 0:
                out[y, x] = acc_c / acc_w
    return out


def main() -> None:
    template = load_template()
    R = view_rotation(20.0, 5.0)
    centre = np.array([0.0, 2.0, 2.0]) + 60.0 * np.array(
        [np.sin(np.radians(20)), 0.1, np.cos(np.radians(20))]
    )
    cam = Camera.centred(R, -R @ centre, 2000.0, 1024, 1024)
    rasterize(cam, template.vertices, template.triangles)
    raster = median_s(partial(rasterize, cam, template.vertices, template.triangles), repeat=21)
    small = Camera.centred(R, -R @ centre, 2000.0 * 96 / 1024, 96, 96)
    face_tris = template.triangles[template.triangles.max(axis=1) < template.regions["face"][1]]
    py_small = median_s(partial(python_raster, small, template.vertices, face_tris), repeat=1)
    ours_small = median_s(partial(rasterize, small, template.vertices, face_tris))
    print(f"rasterize template 1024²: {1e3 * raster:.1f} ms (target 50); at 96² vs a Python loop: "
          f"{1e3 * ours_small:.2f} ms vs {py_small:.2f} s ({py_small / ours_small:.0f}x)")  # fmt: skip

    scene = lps_scene()
    train, held = scene.photos[:5], scene.photos[5]
    extract_atlas(scene.mesh, train, size=256)
    atlas = median_s(partial(extract_atlas, scene.mesh, train, size=2048), repeat=3)
    print(f"atlas 2048² from 5 photos of 1024²: {atlas:.2f} s (target 3)")
    times = {
        b: median_s(partial(extract_atlas, scene.mesh, train, size=2048, blend=b), repeat=3)
        for b in ("paper", "select")
    }
    print(f"  the same, blend select {times['select']:.2f} s, paper {times['paper']:.2f} s "
          f"(multiband, the default, above: {atlas / times['paper']:.2f}x the paper's)")  # fmt: skip
    cyl = median_s(partial(extract_cylindrical, scene.mesh, train, size=1024), repeat=3)
    print(f"cylindrical map 1024² from 5 photos: {cyl:.2f} s")
    vd = ViewDependentRenderer(scene.mesh, train)
    vd.render(held.camera, supersample=1)
    t1 = median_s(partial(vd.render, held.camera, supersample=1), repeat=11)
    t2 = median_s(partial(vd.render, held.camera, supersample=2), repeat=3)
    small_cam = lps_camera(15.0, 2.0, 64)
    vd.render(small_cam, supersample=1)
    ours = median_s(partial(vd.render, small_cam, supersample=1))
    print(f"view-dependent render 1024²: {1e3 * t1:.0f} ms (target 100); 2x2 supersampled {1e3 * t2:.0f} ms")
    py_vd = median_s(partial(python_view_dependent, vd, small_cam), repeat=1)
    covered_small = int(rasterize(small_cam, scene.mesh.vertices, scene.mesh.triangles).mask.sum())
    covered_big = int(rasterize(held.camera, scene.mesh.vertices, scene.mesh.triangles).mask.sum())
    per_px_py, per_px_ours = py_vd / covered_small, t1 / covered_big
    print(f"view-dependent render 64²: {1e3 * ours:.2f} ms vs a per-pixel Python loop {1e3 * py_vd:.0f} ms "
          f"({py_vd / ours:.0f}x); per covered pixel {1e6 * per_px_ours:.2f} µs at 1024² vs "
          f"{1e6 * per_px_py:.0f} µs in Python ({per_px_py / per_px_ours:.0f}x)")  # fmt: skip

    from facesynth.images import Photo
    from facesynth.rotation import rodrigues
    from facesynth.texture.registration import register_photos

    rng = np.random.default_rng(3)
    off = []
    for photo in train[:4]:
        axis = rng.normal(size=3)
        turn = rodrigues(np.radians(0.6) * axis / np.linalg.norm(axis))
        off.append(Photo(photo.name, photo.camera.replace(R=turn @ photo.camera.R), photo.image))
    runs = {}
    for jacobian in ("analytic", "numeric"):
        reg = register_photos(scene.mesh, off, jacobian=jacobian)
        took = median_s(partial(register_photos, scene.mesh, off, jacobian=jacobian), repeat=3)
        runs[jacobian] = (took, reg)
    (ta, ra), (tn, rn) = runs["analytic"], runs["numeric"]
    print(f"register 4 photos of 1024²: closed-form Jacobian {ta:.2f} s vs finite differences {tn:.2f} s "
          f"({tn / ta:.1f}x); colour disagreement {ra.rms_before:.4f} -> {ra.rms_after:.4f} "
          f"(finite differences: -> {rn.rms_after:.4f})")  # fmt: skip


if __name__ == "__main__":
    main()
