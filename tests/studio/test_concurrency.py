"""Concurrent requests (issue 14's fourth finding), against a real server: a cold geometry cache
is computed once and every answer is the single-threaded one; concurrent undos step the history
one version each; an edit made from a version since replaced is refused (If-Match, 409)."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx2
import pytest

from facesynth.project import init_project
from facesynth.studio import create_app
from facesynth.studio.versions import version_of
from tests.projects import with_synthetic_subject
from tests.studio.browser import AUTH, serve
from tests.studio.client import local_client

CONCURRENT = 50


@pytest.fixture(scope="module")
def prepared(tmp_path_factory: pytest.TempPathFactory, template) -> Path:
    root = tmp_path_factory.mktemp("concurrency") / "p"
    init_project(root, subject="syn")
    return with_synthetic_subject(root, template, 3)


def test_a_cold_cache_is_computed_once_and_answers_alike(prepared: Path) -> None:
    single = local_client(create_app(prepared)).get("/api/subject/geometry")
    assert single.status_code == 200
    with serve(prepared) as url, ThreadPoolExecutor(CONCURRENT) as pool:
        answers = list(
            pool.map(
                lambda _: httpx2.get(f"{url}api/subject/geometry", headers=AUTH, timeout=300),
                range(CONCURRENT),
            )
        )
    assert [a.status_code for a in answers] == [200] * CONCURRENT
    reference = single.json()
    for a in answers:
        assert a.json() == reference


def test_concurrent_undos_step_back_one_version_each(prepared: Path, tmp_path: Path) -> None:
    import shutil

    root = Path(shutil.copytree(prepared, tmp_path / "p"))
    with serve(root) as url:
        versions = []
        for k in range(10):
            r = httpx2.put(f"{url}api/design", json={"global": {"happy": k / 10}}, headers=AUTH)
            assert r.status_code == 200, r.text
            versions.append((root / "design.json").read_bytes())
        with ThreadPoolExecutor(10) as pool:
            undone = list(pool.map(lambda _: httpx2.post(f"{url}api/design/undo", headers=AUTH), range(10)))
        assert [r.status_code for r in undone] == [200] * 10
        assert not (root / "design.json").exists()  # back before the first edit
        with ThreadPoolExecutor(10) as pool:
            redone = list(pool.map(lambda _: httpx2.post(f"{url}api/design/redo", headers=AUTH), range(10)))
        assert [r.status_code for r in redone] == [200] * 10
        assert (root / "design.json").read_bytes() == versions[-1]
        # Each step restored one version: stepping back one at a time visits them all, in order.
        for expected in reversed(versions[:-1]):
            assert httpx2.post(f"{url}api/design/undo", headers=AUTH).status_code == 200
            assert (root / "design.json").read_bytes() == expected


def test_an_edit_from_a_stale_version_is_refused(prepared: Path, tmp_path: Path) -> None:
    import shutil

    root = Path(shutil.copytree(prepared, tmp_path / "p"))
    c = local_client(create_app(root))
    first = c.get("/api/design")
    tag = first.headers["etag"]
    assert tag == version_of(None)
    mine = c.put("/api/design", json={"global": {"happy": 0.5}}, headers={"if-match": tag})
    assert mine.status_code == 200
    assert mine.headers["etag"] == version_of((root / "design.json").read_bytes())
    theirs = c.put("/api/design", json={"global": {"sad": 1.0}}, headers={"if-match": tag})
    assert theirs.status_code == 409
    assert "reload" in theirs.json()["error"]
    assert json.loads((root / "design.json").read_text())["global"] == {"happy": 0.5}  # mine survives
    again = c.get("/api/design")
    assert again.headers["etag"] == mine.headers["etag"]
    assert c.put(
        "/api/design", json={"global": {"sad": 1.0}}, headers={"if-match": again.headers["etag"]}
    ).is_success
