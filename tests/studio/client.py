"""The studio's test client as this computer's browser would be: a loopback address and Host,
and the studio's token (:mod:`facesynth.studio.trust`)."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.testclient import TestClient

from facesynth.studio.trust import TOKEN_HEADER

LOCAL = ("127.0.0.1", 50000)
BASE_URL = "http://127.0.0.1:8765"


def local_client(
    app: FastAPI, *, client: tuple[str, int] = LOCAL, token: bool = True, raise_server_exceptions: bool = True
) -> TestClient:
    """A test client of ``app`` at ``BASE_URL`` from ``client``, with the token unless not."""
    c = TestClient(app, base_url=BASE_URL, client=client, raise_server_exceptions=raise_server_exceptions)
    if token:
        c.headers[TOKEN_HEADER] = app.state.token
    return c
