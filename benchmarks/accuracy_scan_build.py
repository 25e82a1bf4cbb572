"""Geometry against a real face: ``facesynth build`` on renders of the LPS head scan alone.

Issue 6's third "Show" item. The scan (Lee Perry-Smith, CC BY 3.0) is rendered with its own
texture from five cameras within 35 degrees of frontal (dlib's frontal detector gives up beyond
about 40 degrees on this closed-eyed, bald head); ``facesynth build`` runs on the renders alone
(automatic landmarks, no view hints, no intrinsics). Printed: the mean distance from the narrow
face (ICT vertices 0-6705) to the scan's surface after a similarity alignment (ICP), for the
untouched template and the fit, and their ratio (target <= 0.85); and the recovered cameras'
relative rotations and focal length against the true ones.

Run: ``.venv/bin/python benchmarks/accuracy_scan_build.py``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.camera_file import load_cameras
from facesynth.images import save_image
from facesynth.meshio import read_obj_vertices
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.project.scan_eval import SCAN_VIEWS, narrow_face_to_scan_mm
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import lps_scene
from facesynth.template import load_template


def main() -> None:
    t0 = time.perf_counter()
    scene = lps_scene(SCAN_VIEWS)
    print(f"rendered {len(scene.photos)} views in {time.perf_counter() - t0:.1f} s")
    template = load_template()
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, photo in enumerate(scene.photos):
            f = Path(tmp) / f"cam{k}.png"
            save_image(f, photo.image)
            files.append(f)
        root = Path(tmp) / "lps"
        for label, settings in (
            ("with stereo points", BuildSettings()),
            ("landmarks only", BuildSettings(stereo_points=0)),
        ):
            init_project(root / label.replace(" ", "-"), subject="lps", settings=settings)
            add_photos(root / label.replace(" ", "-"), "neutral", files)
            t0 = time.perf_counter()
            report = build_project(root / label.replace(" ", "-"))
            if report.failed:
                print(f"{label}: build failed: {report.failed}")
                continue
            folder = root / label.replace(" ", "-") / "expressions" / "neutral"
            fit = read_obj_vertices(folder / "mesh.obj")
            d_t = narrow_face_to_scan_mm(template.vertices, template)
            d_f = narrow_face_to_scan_mm(fit, template)
            cams = load_cameras(folder / "cameras.json").cameras
            truth = {f"cam{k}": p.camera for k, p in enumerate(scene.photos)}
            rot = [
                float(rotation_angle_deg(cams[v].R @ cams["cam2"].R.T, truth[v].R @ truth["cam2"].R.T))
                for v in truth
                if v != "cam2"
            ]
            focal = 100.0 * (cams["cam2"].f / truth["cam2"].f - 1.0)
            print(
                f"{label:>20}: build {time.perf_counter() - t0:.1f} s; narrow face to scan: template "
                f"{d_t:.2f} mm, fit {d_f:.2f} mm, ratio {d_f / d_t:.3f}; relative rotations off by "
                f"{np.mean(rot):.2f} deg on average (worst {max(rot):.2f}); focal {focal:+.1f} %"
            )


if __name__ == "__main__":
    main()
