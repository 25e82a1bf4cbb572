"""Geometry against a real face: `facesynth build` on renders of the LPS scan alone."""

from __future__ import annotations

from pathlib import Path

import pytest

from facesynth.images import save_image
from facesynth.meshio import read_obj_vertices
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.scan_eval import SCAN_VIEWS, narrow_face_to_scan_mm
from facesynth.synth.scan import lps_scene
from facesynth.template import Template

pytestmark = pytest.mark.slow

# Issue 6's target: the fitted narrow face at most 0.85 x the template's distance to the scan
# (measured: 1.44 mm against 1.85 mm, 0.78).
MAX_RATIO = 0.85


def test_build_on_scan_renders_beats_the_template(tmp_path: Path, template: Template) -> None:
    scene = lps_scene(SCAN_VIEWS)
    files = []
    for k, photo in enumerate(scene.photos):
        files.append(tmp_path / f"cam{k}.png")
        save_image(files[-1], photo.image)
    root = tmp_path / "lps"
    init_project(root, subject="lps")
    add_photos(root, "neutral", files)
    report = build_project(root)
    assert report.ok, report.failed
    fit = read_obj_vertices(root / "expressions" / "neutral" / "mesh.obj")
    d_template = narrow_face_to_scan_mm(template.vertices, template)
    d_fit = narrow_face_to_scan_mm(fit, template)
    assert d_fit <= MAX_RATIO * d_template, (d_fit, d_template)


def test_landmarks_are_matched_from_the_most_frontal_photograph(tmp_path: Path) -> None:
    """No view hints and a side view in the middle of the list (as 16 photographs listed row by
    row have): the landmark stage re-matches the others' marks to the most frontal photograph,
    found from the landmarks, not to the middle one."""
    import json

    views = ((-25.0, 5.0), (-35.0, 0.0), (30.0, 0.0), (4.0, -3.0), (20.0, 5.0))
    scene = lps_scene(views, size=512)
    files = []
    for (az, _), photo in zip(views, scene.photos, strict=True):
        files.append(tmp_path / f"az{az:.0f}.png")
        save_image(files[-1], photo.image)
    root = tmp_path / "lps"
    init_project(root, subject="lps")
    add_photos(root, "neutral", files)
    assert build_project(root, until="landmarks").ok
    report = json.loads((root / "expressions" / "neutral" / "landmarks.json").read_text())
    assert report["reference"] == "az4"
