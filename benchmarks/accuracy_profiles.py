"""Profiles and the back: every photograph used (issue 13, "Profiles").

The LPS head scan (CC BY 3.0) is rendered over a plain green from -90 to +90 degrees and from
behind, and ``facesynth build`` runs on the renders alone (automatic landmarks, no hints, no
intrinsics). The landmark detector (MediaPipe's) reads the views within about 60 degrees of
frontal; the others are placed by feature matches against the model built from those
(:mod:`facesynth.pose.place`). Printed: which views were placed and each placed camera's error
(its rotation relative to the frontal camera against the truth's, degrees); the whole head's
mean distance above the chin to the scan (:func:`facesynth.project.scan_eval.head_to_scan_mm`)
for the untouched template, the build without silhouettes and the build (target <= 0.8x the
template's); and, for a held-out view (az 25, el 2) rendered from the build, its camera located
as ``facesynth locate`` does (re-matched landmarks, then feature matches), the error of that
camera, the PSNR over the face (the polygon of its detected jawline and brows) and the head
outline's IoU above the chin against the scan's coverage. Built twice: with everything
(placement, silhouettes; after) and from the views with a face alone and no silhouettes
(before). Pictures (truth | build) of the held-out view go to ``artifacts/profiles_*.png``, and
turntables (the scan above, the build below) to
``artifacts/profiles_turntable_*.png``.

Run: ``.venv/bin/python benchmarks/accuracy_profiles.py``
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.camera_file import load_cameras
from facesynth.fit.silhouette import head_triangles, silhouette_iou
from facesynth.images import load_image, save_image
from facesynth.landmarks import detect_landmarks
from facesynth.meshio import read_obj_vertices
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.project.holdout import face_region
from facesynth.project.layout import ExpressionFolder
from facesynth.project.locate import locate_photo
from facesynth.project.scan_eval import head_to_scan_mm, narrow_face_to_scan_mm
from facesynth.render import TexturedMesh, render_textured, turntable
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import load_lps_head, lps_camera
from facesynth.template import load_template
from facesynth.texture.metrics import psnr

SIZE = 512
VIEWS = (
    (-90.0, 2.0),
    (-60.0, -3.0),
    (-35.0, 4.0),
    (-15.0, -4.0),
    (0.0, 6.0),
    (15.0, -3.0),
    (35.0, 4.0),
    (60.0, 3.0),
    (90.0, -2.0),
    (180.0, 5.0),
)
FRONTAL = 4
HELD_OUT = (25.0, 2.0)
# The turntables saved for looking at: the front, the sides and the back.
TURNTABLE_AZIMUTHS = (0.0, 60.0, 120.0, 180.0, -120.0, -60.0)
GREEN = np.array([0.0, 1.0, 0.0])
ARTIFACTS = "artifacts"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--keep", help="build in this folder and keep it (default: a temporary one)")
    args = parser.parse_args()
    mesh, texture = load_lps_head()
    template = load_template()
    truth = {f"az{'m' if az < 0 else 'p'}{abs(int(az)):03d}": lps_camera(az, el, SIZE) for az, el in VIEWS}
    names = list(truth)
    Path(ARTIFACTS).mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or scratch
        files = {}
        for name, cam in truth.items():
            image, cover = render_textured(cam, mesh, texture, supersample=2)
            files[name] = Path(tmp) / f"{name}.png"
            save_image(files[name], np.where(cover[..., None] > 0.5, image, GREEN))
        t_head = head_to_scan_mm(template.vertices, template)
        print(f"template: whole head to scan {t_head:.2f} mm")
        for label, settings, views in (
            ("before (faces only, no silhouettes)", BuildSettings(silhouettes=False), names[2:7]),
            ("after (all views, silhouettes)", BuildSettings(), names),
        ):
            root = Path(tmp) / label.split()[0]
            init_project(root, subject="lps", settings=settings)
            add_photos(root, "neutral", [files[v] for v in views])
            t0 = time.perf_counter()
            report = build_project(root)
            took = time.perf_counter() - t0
            if report.failed:
                print(f"{label}: build failed: {report.failed}")
                continue
            folder = root / "expressions" / "neutral"
            vertices = read_obj_vertices(folder / "mesh.obj")
            cams = load_cameras(folder / "cameras.json").cameras
            placed_doc = json.loads((folder / "placed.json").read_text())
            cams_all = dict(cams)
            for v, c in placed_doc["cameras"].items():
                cams_all[v] = Camera.from_json(c)
            ref = names[FRONTAL]
            errors = {}
            for v in views:
                if v in cams_all and v != ref:
                    rel = cams_all[v].R @ cams_all[ref].R.T
                    rel_true = truth[v].R @ truth[ref].R.T
                    errors[v] = float(rotation_angle_deg(rel, rel_true))
            head = head_to_scan_mm(vertices, template)
            face = narrow_face_to_scan_mm(vertices, template)
            print(f"\n{label}: build {took:.1f} s, {len(views)} photographs")
            for v in views:
                by = placed_doc.get("report", {}).get(v, {}).get("features", "sift")
                how = (
                    "landmarks"
                    if v in cams
                    else (f"placed ({by})" if v in placed_doc["cameras"] else "left out")
                )
                err = f"{errors[v]:.2f} deg" if v in errors else "-"
                why = placed_doc["left_out"].get(v, "")
                print(f"  {v}: {how:>17}  relative rotation error {err}  {why}")
            print(
                f"  whole head to scan {head:.2f} mm ({head / t_head:.2f}x the template's); "
                f"narrow face {face:.2f} mm"
            )
            # The held-out camera: located against the model as facesynth locate does (its
            # marks re-matched from the nearest build photograph, then feature matches lifted
            # onto the model; the build's frame and focal length are its own). Located from
            # the fresh detections alone, as this benchmark did until 2026-12-23, the camera
            # was 0.5-0.9 deg off and the PSNR 20.4 / 20.9 dB (before / after) instead of
            # 25.1 / 31.2: the figure measured the location, not the model.
            held = lps_camera(*HELD_OUT, SIZE)
            photo, cover = render_textured(held, mesh, texture, supersample=2)
            photo = np.where(cover[..., None] > 0.5, photo, GREEN)
            held_file = Path(tmp) / "held_out" / "azp025.png"
            held_file.parent.mkdir(exist_ok=True)
            save_image(held_file, photo)
            found = detect_landmarks(photo, name="held-out")
            located_by = locate_photo(root, "neutral", held_file)
            located = located_by.camera
            rel = located.R @ cams_all[ref].R.T
            rel_true = held.R @ truth[ref].R.T
            print(
                f"  held-out camera located by {located_by.by}: relative rotation error "
                f"{rotation_angle_deg(rel, rel_true):.2f} deg"
            )
            model = TexturedMesh.from_template(template, vertices)
            maps = {m: load_image(f) for m, f in ExpressionFolder(folder).texture_files().items()}
            render, _ = render_textured(located, model, maps)
            region = face_region(found.points, SIZE, SIZE)
            iou = silhouette_iou(
                located, vertices, head_triangles(template), cover > 0.5, vertices[template.landmarks68[8]]
            )
            save_image(
                Path(ARTIFACTS) / f"profiles_{label.split()[0]}.png", np.concatenate([photo, render], 1)
            )
            save_image(
                Path(ARTIFACTS) / f"profiles_turntable_{label.split()[0]}.png",
                np.concatenate(
                    [
                        turntable(mesh, texture, azimuths_deg=TURNTABLE_AZIMUTHS, size=256),
                        turntable(model, maps, azimuths_deg=TURNTABLE_AZIMUTHS, size=256),
                    ]
                ),
            )
            db = psnr(render, photo, region)
            print(
                f"  held-out view az {HELD_OUT[0]:+.0f}: face PSNR {db:.2f} dB, "
                f"head IoU above the chin {iou:.3f}"
            )
            state = json.loads((folder / "build.json").read_text())
            print(f"  build.json photos: {json.dumps(state.get('photos', {}))[:400]}")


if __name__ == "__main__":
    main()
