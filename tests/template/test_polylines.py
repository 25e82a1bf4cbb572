from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth.template import Template
from facesynth.template.polylines import POLYLINE_NAMES
from facesynth.template.preview import render_polylines

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
CLOSED = {"right_ear", "left_ear"}  # side-view hulls, not mesh-edge chains


def edges(template: Template) -> set[tuple[int, int]]:
    t = template.triangles
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    return set(map(tuple, e.tolist()))


def test_every_feature_has_a_polyline(template: Template) -> None:
    assert set(template.polylines) == set(POLYLINE_NAMES)
    for name, ids in template.polylines.items():
        assert len(ids) >= 10, name
        assert ids.max() < template.regions["face"][1], name  # on the face part


def test_open_polylines_follow_mesh_edges(template: Template) -> None:
    mesh_edges = edges(template)
    for name, ids in template.polylines.items():
        if name in CLOSED:
            continue
        for a, b in zip(ids[:-1].tolist(), ids[1:].tolist(), strict=True):
            assert (min(a, b), max(a, b)) in mesh_edges, (name, a, b)
        assert len(set(ids.tolist())) == len(ids), name


def test_sides_order_and_corners(template: Template) -> None:
    v = template.vertices
    for name, ids in template.polylines.items():
        x = v[ids, 0]
        if name.startswith("right_"):
            assert np.all(x < 0), name
        if name.startswith("left_"):
            assert np.all(x > 0), name
        if name not in CLOSED and name != "nose_ridge":
            assert x[0] < x[-1], name  # subject's right to left
    for side in ("right", "left"):
        up, low = template.polyline(f"{side}_upper_eyelid"), template.polyline(f"{side}_lower_eyelid")
        assert {up[0], up[-1]} == {low[0], low[-1]}
        assert v[up, 1].mean() > v[low, 1].mean()
    for kind in ("outer", "inner"):
        up, low = template.polyline(f"{kind}_upper_lip"), template.polyline(f"{kind}_lower_lip")
        assert (up[0], up[-1]) == (low[0], low[-1])
        assert v[up, 1].mean() > v[low, 1].mean()
    jaw = template.polyline("jawline")
    assert template.landmarks68[8] in jaw  # through the chin
    assert v[template.polyline("hairline"), 1].min() > v[template.polyline("right_eyebrow"), 1].max()
    for ear in CLOSED:
        ids = template.polyline(ear)
        assert ids[0] == ids[-1]
    with pytest.raises(ValueError, match="does not exist"):
        template.polyline("left_dimple")


def test_picture_of_the_polylines_for_a_person_to_check(template: Template) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "template_polylines.png"
    render_polylines(template, path)
    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert img.shape == (640, 1280, 3)
    # A shaded head (grey) with coloured lines on it, not a blank canvas.
    saturation = img.max(axis=2) - img.min(axis=2)
    assert np.mean(saturation > 80) > 0.002
    assert img.std() > 30
