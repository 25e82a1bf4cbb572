"""Limits act before the work (issue 14's fifth finding): an upload over the cap is refused at
its declared length or as soon as it passes the cap, and a photograph's decoded size is capped
(MAX_IMAGE_PIXELS) in ``facesynth add``, uploads and the build, a truncated one refused when it is
added."""

from __future__ import annotations

import io
import socket
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth.errors import InputError
from facesynth.images import MAX_IMAGE_PIXELS, check_image, load_image
from facesynth.paths import data_root
from facesynth.project import add_photos, init_project
from facesynth.studio import MAX_UPLOAD_BYTES, create_app
from tests.studio.browser import TOKEN, serve
from tests.studio.client import local_client

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"
MB = 1024 * 1024


@pytest.fixture
def project(tmp_path: Path) -> Path:
    root = tmp_path / "p"
    init_project(root, subject="s1")
    return root


def _huge_png(path: Path, pixels: int) -> Path:
    side = int(np.ceil(np.sqrt(pixels)))
    Image.new("L", (side, side)).save(path)  # a few hundred KB on disk, side**2 pixels decoded
    return path


def _answer(sock: socket.socket) -> bytes:
    answer = b""
    try:
        while b"\r\n\r\n" not in answer and (data := sock.recv(65536)):
            answer += data
    except OSError:
        pass
    return answer


def test_an_upload_over_the_cap_is_refused_from_its_length(project: Path) -> None:
    # 500 MB announced, none of it sent: the answer comes before the body.
    with serve(project) as url:
        host, port = url.removeprefix("http://").rstrip("/").split(":")
        sock = socket.create_connection((host, int(port)), timeout=10)
        sock.sendall(
            (
                f"POST /api/expressions/neutral/photos HTTP/1.1\r\nHost: {host}:{port}\r\n"
                f"X-Facesynth-Token: {TOKEN}\r\nContent-Type: multipart/form-data; boundary=b\r\n"
                f"Content-Length: {500 * MB}\r\n\r\n"
            ).encode()
        )
        answer = _answer(sock)
        sock.close()
    assert answer.startswith(b"HTTP/1.1 413"), answer[:100]
    assert not (project / "photos").exists()


def test_a_chunked_upload_stops_being_read_past_the_cap(project: Path) -> None:
    # A real server: the test client reads a whole request before the app sees it.
    with serve(project) as url:
        host, port = url.removeprefix("http://").rstrip("/").split(":")
        sock = socket.create_connection((host, int(port)), timeout=30)
        head = (
            f"POST /api/expressions/neutral/photos HTTP/1.1\r\nHost: {host}:{port}\r\n"
            f"X-Facesynth-Token: {TOKEN}\r\nContent-Type: multipart/form-data; boundary=b\r\n"
            "Transfer-Encoding: chunked\r\n\r\n"
        )
        part = b'--b\r\nContent-Disposition: form-data; name="file"; filename="a.jpg"\r\n\r\n'
        sock.sendall(head.encode() + f"{len(part):x}\r\n".encode() + part + b"\r\n")
        chunk = f"{MB:x}\r\n".encode() + b"x" * MB + b"\r\n"
        sent = 0
        try:
            for _ in range(4 * MAX_UPLOAD_BYTES // MB):  # four times the cap, if it read it all
                sock.sendall(chunk)
                sent += 1
        except OSError:
            pass  # the server answered and closed the connection: the rest was never read
        answer = _answer(sock)
        sock.close()
    assert answer.startswith(b"HTTP/1.1 413"), answer[:100]
    assert sent < 2 * MAX_UPLOAD_BYTES // MB


def test_a_json_body_over_its_cap_is_refused(project: Path) -> None:
    c = local_client(create_app(project))
    r = c.put("/api/design", content=b"[" * (9 * MB), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_a_decompression_bomb_is_refused_from_its_header(project: Path, tmp_path: Path) -> None:
    bomb = _huge_png(tmp_path / "bomb.png", MAX_IMAGE_PIXELS + 1_000_000)
    assert bomb.stat().st_size < 2 * MB
    for read in (check_image, load_image):
        with pytest.raises(InputError, match="MP"):
            read(bomb)
    with pytest.raises(InputError, match="MP"):
        add_photos(project, "neutral", [bomb])
    c = local_client(create_app(project))
    r = c.post(
        "/api/expressions/neutral/photos", files={"file": ("bomb.png", bomb.read_bytes(), "image/png")}
    )
    assert r.status_code == 400
    assert "MP" in r.json()["error"]
    assert not (project / "photos").exists()


def test_a_truncated_photograph_is_refused_when_added(project: Path, tmp_path: Path) -> None:
    whole = (SUBJECT / "neutral" / "left.jpg").read_bytes()
    cut = tmp_path / "left.jpg"
    cut.write_bytes(whole[: len(whole) // 2])
    assert Image.open(io.BytesIO(cut.read_bytes())).size == (1024, 1024)  # the header reads fine
    with pytest.raises(InputError, match="not a readable image"):
        add_photos(project, "neutral", [cut])
    assert not (project / "photos").exists()
