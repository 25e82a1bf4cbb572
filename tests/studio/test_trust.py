"""The studio answers its own page on this computer only (facesynth.studio.trust): the
reproductions of issue 14's first finding, each of which succeeded before the token, the Host and
Origin checks and the JSON content type were required."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from facesynth.paths import data_root
from facesynth.studio import create_app
from facesynth.studio.trust import TOKEN_COOKIE, TOKEN_HEADER
from tests.projects import photo_project, with_synthetic_subject
from tests.studio.client import BASE_URL, local_client

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"
EVIL = "http://evil.example"
PORT = BASE_URL.rsplit(":", 1)[1]


@pytest.fixture(scope="module")
def prepared(tmp_path_factory: pytest.TempPathFactory, template) -> Path:
    root = tmp_path_factory.mktemp("trust") / "p"
    return with_synthetic_subject(photo_project(root), template, 2)


@pytest.fixture
def project(tmp_path: Path, prepared: Path) -> Path:
    return Path(shutil.copytree(prepared, tmp_path / "p"))


def test_every_route_needs_the_token(project: Path) -> None:
    app = create_app(project)
    anonymous = local_client(app, token=False)
    for url in ("/api/project", "/api/expressions/neutral/photos/left", "/api/design"):
        r = anonymous.get(url)
        assert r.status_code == 403, url
        assert "token" in r.json()["error"]
    assert anonymous.get("/api/project", headers={TOKEN_HEADER: "x" * 43}).status_code == 403
    assert anonymous.get("/api/project", headers={TOKEN_HEADER: app.state.token}).status_code == 200
    page = anonymous.get("/")
    assert page.status_code == 403
    assert "token" in page.text


def test_the_printed_address_leaves_a_strict_cookie_for_the_page(project: Path) -> None:
    app = create_app(project)
    browser = local_client(app, token=False)
    r = browser.get(f"/?token={app.state.token}", follow_redirects=False)
    # The token goes into a cookie of this studio's port, and out of the address bar.
    assert r.status_code == 303
    assert r.headers["location"] == "/"
    cookie = r.headers["set-cookie"]
    assert cookie.startswith(f"{TOKEN_COOKIE}_{PORT}={app.state.token}")
    assert "HttpOnly" in cookie
    assert "samesite=strict" in cookie.lower()
    page = browser.get("/")
    assert page.status_code == 200
    assert page.headers["x-frame-options"] == "DENY"  # never inside another page's frame
    # The page's own requests then carry the cookie alone.
    assert browser.get("/api/project").status_code == 200
    assert (
        browser.get("/api/expressions/neutral/photos/left").content
        == (SUBJECT / "neutral" / "left.jpg").read_bytes()
    )
    # Another studio on another port does not see this one's cookie as its own.
    assert browser.get("/api/project", headers={"host": "127.0.0.1:9999"}).status_code == 403


@pytest.mark.parametrize("host", [f"evil.example:{PORT}", "evil.example", f"192.168.1.7:{PORT}"])
def test_a_rebound_host_name_gets_nothing(project: Path, host: str) -> None:
    # DNS rebinding: evil.example now resolves to 127.0.0.1, and its page asks for the photograph.
    c = local_client(create_app(project))
    r = c.get("/api/expressions/neutral/photos/left", headers={"host": host})
    assert r.status_code == 403
    assert "Host" in r.json()["error"]
    annotations = {"format": "facesynth/annotations@1", "expression": "neutral", "images": {}, "points": []}
    r = c.put("/api/expressions/neutral/annotations", json=annotations, headers={"host": host})
    assert r.status_code == 403
    assert not (project / "expressions" / "neutral" / "annotations.json").exists()


@pytest.mark.parametrize("host", [f"localhost:{PORT}", f"127.0.0.1:{PORT}", f"[::1]:{PORT}"])
def test_loopback_names_are_served(project: Path, host: str) -> None:
    c = local_client(create_app(project))
    assert c.get("/api/project", headers={"host": host}).status_code == 200


def test_another_sites_simple_requests_are_refused(project: Path) -> None:
    app = create_app(project)
    c = local_client(app)
    evil = {"origin": EVIL}
    # The requests a page of another site may send without a preflight: text/plain and forms.
    stroke = json.dumps({"vertex": 100, "radius_cm": 50.0, "expression": app.state.token})
    r = c.post("/api/design/paint", content=stroke, headers={**evil, "content-type": "text/plain"})
    assert r.status_code == 403
    r = c.post(
        "/api/expressions/smuggled/photos",
        files={"file": ("x.jpg", (SUBJECT / "neutral" / "left.jpg").read_bytes(), "image/jpeg")},
        headers=evil,
    )
    assert r.status_code == 403
    assert not (project / "photos" / "smuggled").exists()
    r = c.post("/api/build", content="{}", headers={**evil, "content-type": "text/plain"})
    assert r.status_code == 403
    assert app.state.jobs.jobs == {}
    for which in ("undo", "redo"):
        assert c.post(f"/api/design/{which}", headers=evil).status_code == 403
    # A browser that says the request is cross-site is refused too, with or without an Origin.
    assert c.get("/api/project", headers={"sec-fetch-site": "cross-site"}).status_code == 403
    # Another server of this computer (another port) is the same site, and no better.
    assert c.get("/api/project", headers={"sec-fetch-site": "same-site"}).status_code == 403
    for bad in ("http://[::1", "http://evil.example:99999"):
        assert c.get("/api/project", headers={"origin": bad}).status_code == 403
    assert c.get("/api/project", headers={"host": "[::1"}).status_code == 403
    assert c.get("/api/project", headers={"origin": "null"}).status_code == 403


def test_the_studios_own_page_may_post(project: Path) -> None:
    c = local_client(create_app(project))
    own = {"origin": BASE_URL, "sec-fetch-site": "same-origin"}
    r = c.put("/api/design", json={"global": {}}, headers=own)
    assert r.status_code == 200, r.text


def test_json_routes_need_the_json_content_type(project: Path) -> None:
    c = local_client(create_app(project))
    design = json.dumps({"global": {}})
    for kind in ("text/plain", "application/x-www-form-urlencoded", None):
        headers = {} if kind is None else {"content-type": kind}
        r = c.put("/api/design", content=design, headers=headers)
        assert r.status_code == 415, kind
        assert "application/json" in r.json()["error"]
    assert not (project / "design.json").exists()
    assert c.put(
        "/api/design", content=design, headers={"content-type": "application/json; charset=utf-8"}
    ).is_success


def test_remote_clients_need_the_token_too(project: Path) -> None:
    app = create_app(project, allow_remote=True)
    remote = local_client(app, client=("192.168.1.7", 40000), token=False)
    assert remote.get("/api/project", headers={"host": "studio.lan:8000"}).status_code == 403
    remote.headers[TOKEN_HEADER] = app.state.token
    assert remote.get("/api/project", headers={"host": "studio.lan:8000"}).status_code == 200


def test_a_short_token_is_refused(project: Path) -> None:
    from facesynth.errors import InputError

    with pytest.raises(InputError, match="token"):
        create_app(project, token="abc")


def test_static_front_end_files_need_no_token(project: Path) -> None:
    c = TestClient(create_app(project), base_url=BASE_URL, client=("127.0.0.1", 50000))
    assert c.get("/assets/does-not-exist.js").status_code == 404  # not a 403
