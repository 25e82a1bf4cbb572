"""The studio's API with the framework's test client: loopback only, safe names, atomic edits
with undo/redo, bounded uploads, a build in the background."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from facesynth.paths import data_root
from facesynth.project import add_photos, init_project
from facesynth.studio import create_app
from facesynth.studio.jobs import JobRunner
from tests.projects import photo_project
from tests.studio.client import local_client

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return photo_project(tmp_path / "p")


def _annotations(expression: str = "neutral") -> dict:
    return {
        "format": "facesynth/annotations@1",
        "expression": expression,
        "images": {"left": {"width": 1024, "height": 1024}, "middle": {"width": 1024, "height": 1024}},
        "points": [{"vertex": 1225, "use": "pose", "at": {"left": [400.0, 600.0], "middle": [420.5, 610.0]}}],
    }


def test_remote_clients_are_refused(project: Path) -> None:
    remote = local_client(create_app(project), client=("192.168.1.7", 40000))
    r = remote.get("/api/project")
    assert r.status_code == 403
    assert "allow-remote" in r.json()["error"]
    allowed = local_client(create_app(project, allow_remote=True), client=("192.168.1.7", 40000))
    assert allowed.get("/api/project").status_code == 200


def test_project_and_photos(project: Path) -> None:
    c = local_client(create_app(project))
    doc = c.get("/api/project").json()
    assert doc["subject"] == "s1"
    assert list(doc["expressions"]["neutral"]["photos"]) == ["left", "middle"]
    r = c.get("/api/expressions/neutral/photos/left")
    assert r.status_code == 200
    assert r.content == (SUBJECT / "neutral" / "left.jpg").read_bytes()
    assert c.get("/api/expressions/neutral/photos/right").status_code == 404
    assert c.get("/api/expressions/smile/photos/left").status_code == 404


@pytest.mark.parametrize("bad", ["..%2F..%2Fetc", "..", "a%2Fb", ".hidden"])
def test_path_traversal_is_refused(project: Path, bad: str) -> None:
    c = local_client(create_app(project))
    r = c.get(f"/api/expressions/neutral/photos/{bad}")
    assert r.status_code in (400, 404)
    r = c.get(f"/api/expressions/{bad}/annotations")
    assert r.status_code in (400, 404)


def test_edits_are_saved_at_once_and_undone(project: Path) -> None:
    c = local_client(create_app(project))
    path = project / "expressions" / "neutral" / "annotations.json"
    first = _annotations()
    assert c.put("/api/expressions/neutral/annotations", json=first).json()["undo"] == 1
    assert json.loads(path.read_text())["points"][0]["at"]["left"] == [400.0, 600.0]
    second = _annotations()
    second["points"][0]["at"]["left"] = [410.0, 605.0]
    c.put("/api/expressions/neutral/annotations", json=second)
    assert json.loads(path.read_text())["points"][0]["at"]["left"] == [410.0, 605.0]
    assert c.post("/api/expressions/neutral/annotations/undo").status_code == 200
    assert json.loads(path.read_text())["points"][0]["at"]["left"] == [400.0, 600.0]
    assert c.post("/api/expressions/neutral/annotations/redo").json()["redo"] == 0
    assert json.loads(path.read_text())["points"][0]["at"]["left"] == [410.0, 605.0]
    c.post("/api/expressions/neutral/annotations/undo")
    c.post("/api/expressions/neutral/annotations/undo")
    assert not path.exists()  # back to before the first edit
    assert c.post("/api/expressions/neutral/annotations/undo").status_code == 409


def test_bad_annotations_get_4xx_and_write_nothing(project: Path) -> None:
    c = local_client(create_app(project))
    path = project / "expressions" / "neutral" / "annotations.json"
    c.put("/api/expressions/neutral/annotations", json=_annotations())
    saved = path.read_bytes()
    r = c.put(
        "/api/expressions/neutral/annotations",
        content=b"{not json",
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 400
    assert "not valid JSON" in r.json()["error"]
    bad = _annotations()
    bad["points"][0]["at"]["nowhere"] = [1.0, 2.0]
    r = c.put("/api/expressions/neutral/annotations", json=bad)
    assert r.status_code == 400
    assert "nowhere" in r.json()["error"]
    r = c.put("/api/expressions/neutral/annotations", json=_annotations("smile"))
    assert r.status_code == 400
    assert path.read_bytes() == saved


def test_uploads_are_checked(project: Path, tmp_path: Path) -> None:
    c = local_client(create_app(project))
    good = (SUBJECT / "neutral" / "right.jpg").read_bytes()
    r = c.post("/api/expressions/neutral/photos", files={"file": ("right.jpg", good, "image/jpeg")})
    assert r.status_code == 200
    assert r.json()["views"] == ["left", "middle", "right"]
    before = (project / "project.json").read_bytes()
    r = c.post(
        "/api/expressions/neutral/photos", files={"file": ("fake.jpg", b"GIF89a not really", "image/jpeg")}
    )
    assert r.status_code == 400
    r = c.post("/api/expressions/neutral/photos", files={"file": ("cut.jpg", good[:4000], "image/jpeg")})
    assert r.status_code == 400
    r = c.post("/api/expressions/neutral/photos", files={"file": ("notes.txt", b"hello", "text/plain")})
    assert r.status_code == 400
    r = c.post("/api/expressions/neutral/photos", files={"file": ("../../evil.jpg", good, "image/jpeg")})
    assert r.status_code in (200, 400)  # the directory part is dropped: never written outside
    assert not (project.parent / "evil.jpg").exists()
    assert (project / "project.json").read_bytes() != before or r.status_code == 400


def test_upload_size_limit(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import facesynth.studio.app as app_module

    monkeypatch.setattr(app_module, "MAX_UPLOAD_BYTES", 10_000)
    c = local_client(create_app(project))
    big = (SUBJECT / "neutral" / "right.jpg").read_bytes()
    r = c.post("/api/expressions/neutral/photos", files={"file": ("right.jpg", big, "image/jpeg")})
    assert r.status_code == 413


def test_build_runs_in_the_background(project: Path) -> None:
    calls = []

    def fake_build(root: Path, *, only: list[str] | None, echo, until: str) -> object:  # type: ignore[no-untyped-def]
        calls.append((only, until))
        echo("neutral/landmarks: done")
        return type("Report", (), {"failed": {}})()

    app = create_app(project)
    app.state.jobs.__init__(project, build=fake_build)  # type: ignore[misc]
    c = local_client(app)
    r = c.post("/api/build", json={"only": ["neutral"], "until": "pose"})
    assert r.status_code == 202
    job = app.state.jobs.wait(r.json()["job"])
    assert job.status == "done"
    doc = c.get(f"/api/jobs/{job.id}").json()
    assert doc["lines"] == ["neutral/landmarks: done"]
    events = c.get(f"/api/jobs/{job.id}/events").text
    assert "neutral/landmarks: done" in events
    assert "event: end" in events
    assert calls == [(["neutral"], "pose")]
    assert c.post("/api/build", json={"until": "paint"}).status_code == 400
    assert c.post("/api/build", json={"only": ["nobody"]}).status_code == 404
    assert (
        c.post("/api/build", content=b"[1,", headers={"content-type": "application/json"}).status_code == 400
    )
    assert isinstance(app.state.jobs, JobRunner)
    shutil.rmtree(project / "expressions", ignore_errors=True)


def test_studio_command_refuses_a_public_address(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from facesynth.cli import main

    assert main(["studio", str(project), "--host", "0.0.0.0", "--no-browser"]) == 1
    assert "--allow-remote" in capsys.readouterr().err


def test_studio_needs_a_project(tmp_path: Path) -> None:
    from facesynth.errors import ProjectError

    with pytest.raises(ProjectError, match="not a facesynth project"):
        create_app(tmp_path)


def test_thumbnails_render_built_expressions(project: Path, template) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from facesynth.images import load_image, save_image
    from facesynth.meshio import write_obj

    c = local_client(create_app(project))
    assert c.get("/api/expressions/neutral/thumbnail").status_code == 404  # not built yet
    folder = project / "expressions" / "neutral"
    write_obj(folder / "mesh.obj", template, template.vertices, mtllib="mesh.mtl")
    save_image(folder / "texture.png", np.full((64, 64, 3), (0.8, 0.5, 0.3)))
    (folder / "mesh.mtl").write_text("newmtl M_Face\nKd 1 1 1\nmap_Kd texture.png\n")
    r = c.get("/api/expressions/neutral/thumbnail?size=128")
    assert r.status_code == 200
    assert r.headers["content-type"] == "image/png"
    image = load_image(folder / "thumbnail_128.png")
    assert image.shape == (128, 128, 3)
    skin = np.all(np.abs(image - (0.8, 0.5, 0.3)) < 0.1, axis=2)
    assert skin.mean() > 0.1  # the face, in its texture's colour, fills part of the picture
    assert c.get("/api/expressions/neutral/thumbnail?size=128").content == r.content  # cached
    assert c.get("/api/expressions/neutral/thumbnail?size=5000").status_code == 400


def test_timeline_is_validated_saved_and_undone(project: Path) -> None:
    c = local_client(create_app(project))
    assert c.get("/api/timeline").status_code == 404
    doc = {
        "format": "facesynth/timeline@1",
        "duration": 2.0,
        "fps": 24,
        "tracks": {
            "blend": [{"time": 0.0, "value": {"neutral": 1.0}}, {"time": 2.0, "value": {"smile": 1.0}}]
        },
    }
    assert c.put("/api/timeline", json=doc).status_code == 200
    assert json.loads((project / "timeline.json").read_text())["duration"] == 2.0
    bad = dict(doc, duration=-1)
    r = c.put("/api/timeline", json=bad)
    assert r.status_code == 400
    assert "duration" in r.json()["error"]
    assert json.loads((project / "timeline.json").read_text())["duration"] == 2.0
    assert c.post("/api/timeline/undo").status_code == 200
    assert not (project / "timeline.json").exists()
    assert c.post("/api/timeline/redo").status_code == 200
    assert c.get("/api/timeline").json()["fps"] == 24


def test_blend_render(tmp_path: Path, template) -> None:  # type: ignore[no-untyped-def]
    import io

    from PIL import Image

    from facesynth.expression import synthetic_subject
    from facesynth.expression.io import save_subject

    root = tmp_path / "p"
    init_project(root)
    c = local_client(create_app(root))
    assert c.post("/api/render/blend", json={"weights": {}}).status_code == 400  # no subject yet
    save_subject(
        root / "subject", synthetic_subject(1, template=template, textures=True, texture_size=64), template
    )
    r = c.post("/api/render/blend", json={"weights": {"happy": 0.5}, "size": 96})
    assert r.status_code == 200
    img = Image.open(io.BytesIO(r.content))
    assert img.size == (96, 96)
    import numpy as np

    pixels = np.asarray(img.convert("RGB"), dtype=float) / 255.0
    assert pixels.std() > 0.05  # a rendered face, not a blank canvas
    assert (pixels.max(axis=2) > 0.05).mean() > 0.2
    assert c.post("/api/render/blend", json={"weights": {"nobody": 1.0}}).status_code == 400
    assert c.post("/api/render/blend", json={"weights": {"happy": "lots"}}).status_code == 400
    assert (
        c.post("/api/render/blend", content=b"{", headers={"content-type": "application/json"}).status_code
        == 400
    )


def test_flagged_transfer_marks_say_where_they_were(project: Path) -> None:
    """Marks the transfer between expressions was unsure of (§5) come with their vertex, label
    and position in the source expression, so the annotate view can show them for review."""
    add_photos(project, "smile", [SUBJECT / "smile" / "left.jpg", SUBJECT / "smile" / "middle.jpg"])
    c = local_client(create_app(project))
    assert c.put("/api/expressions/neutral/annotations", json=_annotations()).status_code == 200
    folder = project / "expressions" / "smile"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "transfer.json").write_text(
        json.dumps(
            {
                "format": "facesynth/transfer@1",
                "source": "neutral",
                "flagged": [
                    {"kind": "point", "index": 0, "sample": 0, "image": "middle", "confidence": 0.41}
                ],
                "marks": 2,
            }
        )
    )
    flagged = c.get("/api/expressions/smile/transfer").json()["flagged"]
    assert flagged == [
        {
            "kind": "point",
            "index": 0,
            "sample": 0,
            "image": "middle",
            "confidence": 0.41,
            "vertex": 1225,
            "label": None,
            "guess": [420.5, 610.0],
        }
    ]
    assert c.get("/api/expressions/neutral/transfer").json()["flagged"] == []  # none transferred


def test_the_person_mask_outline_is_served_for_the_annotate_view(project: Path) -> None:
    import base64

    import numpy as np

    from facesynth.images import save_image

    c = local_client(create_app(project))
    assert c.get("/api/expressions/neutral/mask_outline/left").status_code == 404  # not cut yet
    mask = np.zeros((1024, 1024))
    mask[200:700, 300:650] = 1.0  # the user's own mask, a rectangle
    save_image(project / "expressions" / "neutral" / "masks" / "left.png", mask)
    doc = c.get("/api/expressions/neutral/mask_outline/left").json()
    assert (doc["width"], doc["height"]) == (1024, 1024)
    seg = np.frombuffer(base64.b64decode(doc["segments"]), dtype="<f4").reshape(-1, 4)
    assert len(seg) >= 4
    xs, ys = seg[:, [0, 2]].ravel(), seg[:, [1, 3]].ravel()
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (300, 649, 200, 699)
    assert c.get("/api/expressions/neutral/mask_outline/middle").status_code == 404
    assert c.get("/api/expressions/nope/mask_outline/left").status_code == 404
