"""Documents from the browser name files inside the project only, and error messages name no
folder of the disk (issue 14's second finding)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from facesynth.images import save_image
from facesynth.paths import data_root
from facesynth.studio import create_app
from tests.projects import photo_project
from tests.studio.client import local_client

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return photo_project(tmp_path / "p")


def _annotations(middle_path: str) -> dict:
    return {
        "format": "facesynth/annotations@1",
        "expression": "neutral",
        "images": {
            "left": {"width": 1024, "height": 1024, "path": "../../photos/neutral/left.jpg"},
            "middle": {"width": 1024, "height": 1024, "path": middle_path},
        },
        "points": [{"vertex": 1225, "use": "pose", "at": {"left": [400.0, 600.0], "middle": [420.5, 610.0]}}],
    }


def test_annotations_naming_a_file_outside_the_project_are_refused(project: Path, tmp_path: Path) -> None:
    secret = tmp_path / "secret.png"
    save_image(secret, np.full((8, 8, 3), 0.5, dtype=np.float32))
    c = local_client(create_app(project))
    url = "/api/expressions/neutral/annotations"
    for path in (str(secret), "../../../secret.png", str(Path("/etc/hostname"))):
        r = c.put(url, json=_annotations(path))
        assert r.status_code == 400, path
        message = r.json()["error"]
        assert "inside the project" in message
        assert str(tmp_path) not in message
        assert "/etc" not in message
    assert not (project / "expressions" / "neutral" / "annotations.json").exists()
    # The build's own form, relative to the expression's folder, is what is accepted.
    assert c.put(url, json=_annotations("../../photos/neutral/middle.jpg")).status_code == 200


def test_error_messages_leave_the_disk_out(project: Path) -> None:
    c = local_client(create_app(project))
    r = c.post("/api/expressions/neutral/photos", files={"file": ("fake.jpg", b"not a jpeg", "image/jpeg")})
    assert r.status_code == 400
    message = r.json()["error"]
    assert "fake.jpg" in message  # which file is said ...
    assert tempfile.gettempdir() not in message  # ... where the server kept it is not
    assert str(project) not in message
