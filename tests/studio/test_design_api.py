"""The studio's rendering and design API on a synthetic subject: geometry the browser can draw,
weights computed by the library, painting with undo, timeline sampling, exports, bad input."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from facesynth.animation.timeline import Timeline
from facesynth.expression import Subject, regional_weights, synthetic_subject, weight_column
from facesynth.expression.io import save_subject
from facesynth.project import init_project
from facesynth.project.rig import rig_project
from facesynth.rig import ARKIT_NAMES, arkit_weights_to_ict, ict_weights_to_arkit, load_rig
from facesynth.rig.render import texture_weights
from facesynth.studio import create_app
from facesynth.template import Template
from tests.studio.client import local_client


@pytest.fixture(scope="module")
def subject(template: Template) -> Subject:
    return synthetic_subject(4, template=template, textures=True, texture_size=64)


@pytest.fixture
def client(tmp_path: Path, subject: Subject, template: Template) -> TestClient:
    root = tmp_path / "p"
    init_project(root, subject="syn")
    save_subject(root / "subject", subject, template)
    return local_client(create_app(root))


def _f32(s: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype="<f4")


def _u32(s: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype="<u4")


def _weights(client: TestClient) -> tuple[list[str], np.ndarray]:
    r = client.get("/api/design/weights")
    assert r.status_code == 200
    names = json.loads(r.headers["x-expressions"])
    return names, np.frombuffer(r.content, dtype="<f4").reshape(len(names), -1).astype(np.float64)


def test_geometry_is_the_subject(client: TestClient, subject: Subject) -> None:
    g = client.get("/api/subject/geometry").json()
    assert g["names"] == subject.names
    split = _u32(g["split_vertex"])
    uv = _f32(g["uv"]).reshape(-1, 2)
    assert len(uv) == len(split)
    assert split.max() < subject.n_vertices
    for name in subject.names:
        np.testing.assert_allclose(
            _f32(g["positions"][name]).reshape(-1, 3), subject.expressions[name].vertices, atol=1e-4
        )
    for group in g["groups"]:
        full, lod, lod2 = _u32(group["index"]), _u32(group["lod"]), _u32(group["lod2"])
        assert full.max() < len(split)
        assert set(np.unique(lod2)) <= set(np.unique(full))
        assert set(np.unique(lod)) <= set(np.unique(full))
        assert len(lod2) <= len(lod) < len(full)  # borders (many on the teeth) are kept
        for expr in subject.names:
            file = g["textures"][expr][group["material"]]
            assert client.get(f"/api/subject/files/{file}").status_code == 200
    assert client.get("/api/subject/files/subject.json").status_code == 404  # only textures
    assert client.get("/api/subject/files/..%2F..%2Fproject.json").status_code in (400, 404)
    assert client.get("/api/template/geometry").json()["landmarks"]["ibug68"]["vertices"][30] >= 0


def test_design_weights_come_from_the_library(
    client: TestClient, subject: Subject, template: Template
) -> None:
    names, W = _weights(client)
    np.testing.assert_allclose(W[names.index(subject.neutral)], 1.0)  # nothing designed: the neutral
    other = subject.names[1]
    assert client.put("/api/design", json={"mode": "global", "global": {other: 0.4}}).status_code == 200
    _, W = _weights(client)
    np.testing.assert_allclose(W[:, 0], weight_column(subject, {other: 0.4}), atol=1e-6)
    sliders = {"eyes_left": {other: 1.0}, "lower_face_right": {subject.names[2]: 0.7}}
    assert client.put("/api/design", json={"mode": "regional", "regional": sliders}).status_code == 200
    _, W = _weights(client)
    np.testing.assert_allclose(W, regional_weights(subject, template, sliders), atol=1e-6)
    assert client.post("/api/design/undo").status_code == 200  # back to the global design
    assert client.get("/api/design").json()["mode"] == "global"


@pytest.mark.parametrize(
    "bad",
    [
        {"mode": "sideways"},
        {"global": {"nobody": 1.0}},
        {"global": {"x": "much"}},
        {"regional": {"chin": {}}},
        {"rig": {"jaw_open": 0.5}},
        {"rig": {"jawOpen": 1.5}},
        [1, 2, 3],
    ],
)
def test_bad_designs_are_refused_and_nothing_is_written(
    client: TestClient, bad: object, tmp_path: Path
) -> None:
    r = client.put("/api/design", json=bad)
    assert r.status_code == 400
    assert r.json()["error"].startswith("design")
    assert not (tmp_path / "p" / "design.json").exists()
    r = client.put("/api/design", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 400
    assert "JSON" in r.json()["error"]


def test_painting_changes_weights_and_is_undone(client: TestClient, subject: Subject, tmp_path: Path) -> None:
    client.put("/api/design", json={"mode": "paint"})
    other = subject.names[1]
    centre = subject.expressions[subject.neutral].vertices[100].tolist()
    r = client.post(
        "/api/design/paint", json={"centre": centre, "radius": 2.0, "expression": other, "opacity": 0.8}
    )
    assert r.status_code == 200
    doc = r.json()
    idx = _u32(doc["indices"])
    cols = _f32(doc["weights"]).reshape(len(subject.names), -1)
    assert doc["touched"] == len(idx) > 0
    names, W = _weights(client)
    k = names.index(other)
    np.testing.assert_allclose(W[:, idx], cols, atol=1e-6)
    assert W[k, 100] == pytest.approx(0.8, abs=1e-6)
    np.testing.assert_allclose(W.sum(axis=0), 1.0, atol=1e-6)
    untouched = np.setdiff1d(np.arange(W.shape[1]), idx)
    assert np.all(W[k, untouched] == 0)
    saved = tmp_path / "p" / "design_paint.npz"
    assert saved.is_file()
    # A new server (the studio restarted) reads the painting back.
    again = local_client(create_app(tmp_path / "p"))
    np.testing.assert_allclose(_weights(again)[1], W, atol=1e-6)
    assert client.post("/api/design/paint/undo").status_code == 200
    _, W0 = _weights(client)
    assert np.all(W0[k] == 0)
    assert client.post("/api/design/paint/undo").status_code == 409
    assert client.post("/api/design/paint/redo").status_code == 200
    np.testing.assert_allclose(_weights(client)[1], W, atol=1e-6)
    assert client.post("/api/design/paint/sideways").status_code == 404


@pytest.mark.parametrize(
    "bad",
    [
        {"centre": [0, 0], "radius": 1, "expression": "happy"},
        {"centre": [0, 0, 0], "radius": -1, "expression": "happy"},
        {"centre": [0, 0, 0], "radius": 1, "expression": "nobody"},
        {"centre": [0, 0, 0], "radius": 1, "expression": "happy", "opacity": 3},
        {"centre": [0, 0, 0], "radius": "big", "expression": "happy"},
    ],
)
def test_bad_brushes_are_refused(client: TestClient, bad: dict, tmp_path: Path, subject: Subject) -> None:
    bad = {**bad, "expression": subject.names[1] if bad["expression"] == "happy" else bad["expression"]}
    r = client.post("/api/design/paint", json=bad)
    assert r.status_code == 400
    assert "error" in r.json()
    assert not (tmp_path / "p" / "design_paint.npz").exists()


def test_timeline_sampling_matches_the_library(client: TestClient, subject: Subject) -> None:
    other = subject.names[1]
    doc = {
        "format": "facesynth/timeline@1",
        "duration": 2.0,
        "fps": 10,
        "tracks": {
            "blend": [
                {"time": 0, "value": {}},
                {"time": 2, "value": {other: 1.0}, "easing": [0.42, 0, 0.58, 1]},
            ],
            "gaze": [{"time": 0, "value": [0, 0]}, {"time": 2, "value": [10, -5]}],
        },
    }
    r = client.post("/api/timeline/sample", json={"timeline": doc, "fps": 10})
    assert r.status_code == 200
    s = r.json()
    tl = Timeline.from_json(doc)
    assert len(s["times"]) == 21
    for i in (0, 7, 20):
        state = tl.sample(s["times"][i])
        np.testing.assert_allclose(s["weights"][i], weight_column(subject, state.weights), atol=1e-12)
        np.testing.assert_allclose(s["gaze_deg"][i], state.gaze_deg, atol=1e-12)
    assert client.post("/api/timeline/sample", json={"timeline": doc, "fps": 0}).status_code == 400
    assert client.post("/api/timeline/sample", json={}).status_code == 400  # nothing saved yet
    bad = {**doc, "tracks": {"blend": [{"time": 0, "value": {"nobody": 1.0}}]}}
    assert client.post("/api/timeline/sample", json={"timeline": bad}).status_code == 400


def test_exports_run_as_jobs(client: TestClient, tmp_path: Path) -> None:
    assert client.post("/api/export", json={"kind": "stl"}).status_code == 400
    r = client.post("/api/export", json={"kind": "video"})
    assert r.status_code == 400  # no timeline yet
    assert "timeline" in r.json()["error"]
    r = client.post("/api/export", json={"kind": "glb"})
    assert r.status_code == 202
    job = client.app.state.jobs.wait(r.json()["job"])  # type: ignore[attr-defined]
    assert job.status == "done", job.lines
    got = client.get(str(job.result["url"]))
    assert got.status_code == 200
    assert got.content[:4] == b"glTF"
    assert client.get("/api/exports/animation.mp4").status_code == 404
    assert client.get("/api/exports/..%2Fproject.json").status_code == 404


def test_overlay_needs_a_fitted_expression(client: TestClient) -> None:
    assert client.get("/api/expressions/neutral/overlay/left").status_code == 404
    assert client.get("/api/expressions/neutral/transfer").status_code == 404  # no such expression


def test_view_textures_need_a_built_expression(client: TestClient, tmp_path: Path) -> None:
    from facesynth.paths import data_root
    from facesynth.project import add_photos

    photo = data_root() / "data" / "utwente-3cam" / "subject1" / "neutral" / "left.jpg"
    add_photos(tmp_path / "p", "neutral", [photo])
    r = client.get("/api/expressions/neutral/view_textures")
    assert r.status_code == 404  # photos but no fitted mesh and cameras yet
    assert "fitted" in r.json()["error"]
    assert client.get("/api/expressions/neutral/view_textures?size=999").status_code == 400
    assert client.get("/api/expressions/nobody/view_textures").status_code == 404
    assert client.get("/api/expressions/neutral/view_textures.png").status_code == 404


def test_the_rig_mode_poses_the_persons_rig(client: TestClient, subject: Subject, tmp_path: Path) -> None:
    """The design's 52 ARKit sliders (the rig mode, issue 16): the server poses the rig and
    blends the captured expressions' textures by how near the weights are to theirs."""
    assert client.get("/api/rig").json()["ready"] is False
    assert client.put("/api/design", json={"mode": "rig", "rig": {"jawOpen": 1.0}}).status_code == 200
    # No rig yet: the view falls back to the blend's sliders (the saved rig sliders are kept).
    assert client.get("/api/design").json()["mode"] == "global"
    assert client.get("/api/design/weights").status_code == 200
    assert client.get("/api/design/positions").status_code == 409
    rig_project(tmp_path / "p")
    assert client.get("/api/design").json() == {
        **client.get("/api/design").json(),
        "mode": "rig",
        "rig": {"jawOpen": 1.0},
    }
    info = client.get("/api/rig").json()
    assert info["ready"] is True
    assert len(info["names"]) == 52
    rig = load_rig(tmp_path / "p" / "rig")
    r = client.get("/api/design/positions")
    assert r.status_code == 200
    P = np.frombuffer(r.content, dtype="<f4").reshape(-1, 3)
    np.testing.assert_allclose(P, rig.vertices({"jawOpen": 1.0}), atol=1e-4)
    assert np.abs(P - rig.neutral).max() > 0.5  # cm: the jaw opened
    happy = rig.captured["happy"]
    sliders = {k: v for k, v in ict_weights_to_arkit(happy).items() if v > 0}
    assert client.put("/api/design", json={"mode": "rig", "rig": sliders}).status_code == 200
    names, W = _weights(client)
    want = texture_weights(rig, subject, arkit_weights_to_ict(sliders, rig.names))
    np.testing.assert_allclose(W[:, 0], want, atol=1e-4)
    assert W[names.index("happy"), 0] > 0.9  # at the captured smile's weights, its texture
    assert client.put("/api/design", json={"mode": "global"}).status_code == 200
    assert client.get("/api/design/positions").status_code == 409


def test_a_take_is_sampled_for_the_rig_and_its_shapes_are_served(
    client: TestClient, subject: Subject, tmp_path: Path
) -> None:
    """A timeline with a rig track (a take): per frame the 52 ARKit weights and, as the
    textures' weights, the captured expressions' shares; the rig's shapes for the browser to
    pose it, sparse, reproduce the rig."""
    take = {
        "format": "facesynth/timeline@1",
        "duration": 1.0,
        "fps": 10,
        "tracks": {"rig": [{"time": 0.0, "value": {}}, {"time": 1.0, "value": {"jawOpen": 1.0}}]},
    }
    assert (
        client.post("/api/timeline/sample", json={"timeline": take, "fps": 10}).status_code == 400
    )  # no rig
    assert client.get("/api/rig/deltas").status_code == 404
    rig_project(tmp_path / "p")
    rig = load_rig(tmp_path / "p" / "rig")
    r = client.post("/api/timeline/sample", json={"timeline": take, "fps": 10}).json()
    assert len(r["rig"]) == 11
    assert r["rig_names"][ARKIT_NAMES.index("jawOpen")] == "jawOpen"
    assert r["rig"][-1][ARKIT_NAMES.index("jawOpen")] == pytest.approx(1.0)
    assert r["rig"][5][ARKIT_NAMES.index("jawOpen")] == pytest.approx(0.5)
    want = texture_weights(rig, subject, arkit_weights_to_ict({"jawOpen": 1.0}, rig.names))
    np.testing.assert_allclose(r["weights"][-1], want, atol=1e-9)
    doc = client.get("/api/rig/deltas").json()
    assert doc["names"] == list(ARKIT_NAMES)
    shape = doc["shapes"][ARKIT_NAMES.index("jawOpen")]
    ids, deltas = _u32(shape["ids"]), _f32(shape["deltas"]).reshape(-1, 3)
    posed = rig.neutral.copy()
    posed[ids] += deltas
    np.testing.assert_allclose(posed, rig.vertices({"jawOpen": 1.0}), atol=2e-3)  # cm: the floor
    assert len(ids) < rig.n_vertices  # sparse: the skull does not move


def test_a_take_exports_on_the_rig(client: TestClient, tmp_path: Path) -> None:
    """The studio's exports of a take's timeline: the GLB carries the rig's 52 shapes and the
    take as their animation, the video draws the rig; without a rig the job says so."""
    import pygltflib

    take = {
        "format": "facesynth/timeline@1",
        "duration": 0.5,
        "fps": 4,
        "tracks": {"rig": [{"time": 0.0, "value": {}}, {"time": 0.5, "value": {"jawOpen": 1.0}}]},
    }
    assert client.put("/api/timeline", json=take).status_code == 200
    r = client.post("/api/export", json={"kind": "glb"})
    job = client.app.state.jobs.wait(r.json()["job"])  # type: ignore[attr-defined]
    assert job.status == "failed"
    assert any("current rig" in line for line in job.lines), job.lines
    rig_project(tmp_path / "p")
    for kind in ("glb", "video"):
        r = client.post("/api/export", json={"kind": kind, "size": 64})
        job = client.app.state.jobs.wait(r.json()["job"])  # type: ignore[attr-defined]
        assert job.status == "done", job.lines
    gltf = pygltflib.GLTF2().load_binary(str(tmp_path / "p" / "exports" / "subject.glb"))
    names = gltf.meshes[0].extras["targetNames"]
    assert set(ARKIT_NAMES) <= set(names)
    assert gltf.animations
