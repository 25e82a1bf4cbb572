"""``facesynth build`` with photographs that have no readable face: a profile placed against the
model by feature matches, placed again against the head the silhouettes shaped; a view from
behind, which matches nothing, placed by the head's outline; both used by the fit and the
texture."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.camera_file import load_cameras
from facesynth.images import save_image
from facesynth.project import add_photos, build_project, init_project
from facesynth.render import render_textured
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import load_lps_head, lps_camera

pytestmark = pytest.mark.slow

SIZE = 512
VIEWS = {
    "left": (-30.0, 4.0),
    "front": (0.0, 6.0),
    "right": (30.0, -4.0),
    "profile": (80.0, 2.0),
    "back": (180.0, 5.0),
}
# The profile's rotation relative to the frontal camera, against the truth's (the build's own
# cameras err by 1-1.5 degrees; the profile, placed from a fitted head, by a little more).
MAX_PROFILE_ERR_DEG = 3.0
# The view from behind, placed by its outline against a head fitted from the front and a
# profile (6 deg on the benchmark's LPS profiles).
MAX_BACK_ERR_DEG = 10.0


def test_a_profile_and_a_back_view_are_placed_and_used(tmp_path: Path) -> None:
    mesh, texture = load_lps_head()
    files = []
    for name, (az, el) in VIEWS.items():
        image, cover = render_textured(lps_camera(az, el, SIZE), mesh, texture, supersample=2)
        files.append(tmp_path / f"{name}.png")
        save_image(files[-1], np.where(cover[..., None] > 0.5, image, np.array([0.0, 1.0, 0.0])))
    root = tmp_path / "lps"
    init_project(root, subject="lps")
    add_photos(root, "neutral", files)
    report = build_project(root)
    assert report.ok, report.failed

    folder = root / "expressions" / "neutral"
    placed = json.loads((folder / "placed.json").read_text())
    assert set(placed["cameras"]) == {"profile", "back"}
    assert placed["left_out"] == {}
    # Placed twice: against the fit to the marks, then against the refined head.
    assert "turned_when_placed_again_deg" in placed["report"]["profile"]
    assert placed["report"]["back"]["features"] == "outline"
    front = load_cameras(folder / "cameras.json").cameras["front"]
    truth = {v: lps_camera(*VIEWS[v], SIZE) for v in ("profile", "back", "front")}
    for view, limit in (("profile", MAX_PROFILE_ERR_DEG), ("back", MAX_BACK_ERR_DEG)):
        camera = Camera.from_json(placed["cameras"][view])
        err = rotation_angle_deg(camera.R @ front.R.T, truth[view].R @ truth["front"].R.T)
        assert err < limit, view

    photos = json.loads((folder / "build.json").read_text())["photos"]
    for view, how in (("profile", "feature matches"), ("back", "its outline")):
        assert "texture" in photos[view]["used_by"]
        assert any(u.startswith(f"fit (placed by {how}") for u in photos[view]["used_by"])
        assert "no face found" in photos[view]["why_not"]
