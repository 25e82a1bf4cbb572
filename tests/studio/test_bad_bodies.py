"""Malformed and wrongly typed bodies get a 4xx naming the problem, never a 500 (issue 14's sixth
finding: 100,000 levels of nested JSON, ``{"kind": []}``). A field a route does not know is
ignored, so some of these bodies are taken."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from facesynth.project import init_project
from facesynth.studio import create_app
from tests.projects import with_synthetic_subject
from tests.studio.client import local_client

ROUTES = [
    ("PUT", "/api/expressions/neutral/annotations"),
    ("PUT", "/api/timeline"),
    ("PUT", "/api/design"),
    ("POST", "/api/design/paint"),
    ("POST", "/api/render/blend"),
    ("POST", "/api/export"),
    ("POST", "/api/timeline/sample"),
]
BODIES = [
    b"[]",
    b'"text"',
    b"1",
    b"null",
    b'{"kind": []}',
    b'{"kind": {}}',
    b'{"weights": []}',
    b'{"weights": {"happy": "a lot"}}',
    b'{"only": [1]}',
    b'{"until": []}',
    b'{"global": []}',
    b'{"points": {}}',
    b'{"images": []}',
    b'{"tracks": []}',
    b'{"size": []}',
    b'{"vertex": []}',
    b'{"format": []}',
    b"[" * 100_000 + b"]" * 100_000,
    b'{"a":' * 50_000 + b"1" + b"}" * 50_000,
]


@pytest.fixture(scope="module")
def prepared(tmp_path_factory: pytest.TempPathFactory, template) -> Path:
    root = tmp_path_factory.mktemp("bodies") / "p"
    init_project(root, subject="syn")
    return with_synthetic_subject(root, template, 2)


@pytest.mark.parametrize(("method", "url"), ROUTES)
def test_bad_bodies_never_get_a_500(prepared: Path, tmp_path: Path, method: str, url: str) -> None:
    root = Path(shutil.copytree(prepared, tmp_path / "p"))
    c = local_client(create_app(root), raise_server_exceptions=False)
    for body in BODIES:
        r = c.request(method, url, content=body, headers={"content-type": "application/json"})
        assert r.status_code < 500, (url, body[:40], r.status_code, r.text[:200])
        if r.status_code >= 400:
            assert r.json()["error"], (url, body[:40])
    deep = c.request(method, url, content=BODIES[-2], headers={"content-type": "application/json"})
    if "/expressions/" not in url:  # (that route answers 404 first: the project has no such expression)
        assert deep.status_code == 400
        assert "nested" in deep.json()["error"]


def test_a_full_disk_is_a_507_in_one_line(
    prepared: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno
    import os

    import facesynth.studio.app as app_module

    root = Path(shutil.copytree(prepared, tmp_path / "p"))

    def full(path: Path, document: dict) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(app_module, "atomic_write_json", full)
    c = local_client(create_app(root))
    r = c.put("/api/design", json={"global": {}})
    assert r.status_code == 507
    message = r.json()["error"]
    assert "No space left on device" in message
    assert "free some space" in message
    assert str(root) not in message
    assert "design.json" in message
    assert not (root / "design.json").exists()
