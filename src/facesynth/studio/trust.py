"""Who the studio answers: this computer's browser, holding the token the studio printed.

The trust model is Jupyter's. ``facesynth studio`` makes a random token and prints (and opens)
``http://127.0.0.1:PORT/?token=...``; the page's response keeps the token in a cookie
(``HttpOnly``, ``SameSite=Strict``), which the browser then sends with every request the studio's
own page makes, and with none that another web site makes. Every request must:

- come from a loopback address (unless ``--allow-remote``);
- name a loopback host in its ``Host`` header (unless ``--allow-remote``): a page of
  ``evil.example`` whose name was re-pointed to 127.0.0.1 (DNS rebinding) sends
  ``Host: evil.example:PORT``;
- when the browser says where it comes from (``Origin``, ``Sec-Fetch-Site``), come from the
  studio's own page: a form or ``text/plain`` POST from another site needs no preflight, so CORS
  alone would not stop it;
- carry the token (the cookie, the ``X-Facesynth-Token`` header or a ``?token=`` query), except
  for the front end's static files, which hold nothing of the user's.

JSON bodies must also say ``Content-Type: application/json`` (:func:`require_json`).
"""

from __future__ import annotations

import ipaddress
import secrets
from collections.abc import Awaitable, Callable
from urllib.parse import SplitResult, urlsplit

from fastapi import Request, Response
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse

__all__ = [
    "TOKEN_COOKIE",
    "TOKEN_HEADER",
    "TOKEN_QUERY",
    "cookie_name",
    "is_loopback",
    "new_token",
    "trust_middleware",
]

TOKEN_COOKIE = "facesynth_token"
TOKEN_HEADER = "X-Facesynth-Token"
TOKEN_QUERY = "token"
# Paths served without the token: the built front end's files (code, no user data).
PUBLIC_PREFIXES = ("/assets/",)


def new_token() -> str:
    """A fresh random token (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def is_loopback(host: str | None) -> bool:
    """Whether ``host`` (an address or a name, without a port) is this computer."""
    if not host:
        return False
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return host.lower() in ("localhost", "localhost.")


def _split(url: str) -> SplitResult | None:
    """``url`` split, or None when it cannot be read (``[::1``, a port out of range)."""
    try:
        parts = urlsplit(url)
        _ = parts.port  # raises for a port it cannot read
    except ValueError:
        return None
    return parts


def _host_name(host_header: str) -> str:
    """The name in a ``Host`` header, without its port (``[::1]:8000`` -> ``::1``); "" when
    it cannot be read."""
    parts = _split(f"//{host_header}")
    return (parts.hostname or "") if parts is not None else ""


def cookie_name(host_header: str) -> str:
    """The token's cookie for the studio at ``host_header``'s port: a cookie is sent to every
    port of a host, so each studio keeps its own (two studios do not overwrite each other's, and
    the name says which server it is for)."""
    parts = _split(f"//{host_header}")
    port = parts.port if parts is not None else None
    return f"{TOKEN_COOKIE}_{port}" if port else TOKEN_COOKIE


def _refuse(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _token_of(request: Request, cookie: str) -> str | None:
    return (
        request.headers.get(TOKEN_HEADER)
        or request.cookies.get(cookie)
        or request.query_params.get(TOKEN_QUERY)
    )


def trust_middleware(
    token: str, *, allow_remote: bool
) -> Callable[[Request, Callable[[Request], Awaitable[Response]]], Awaitable[Response]]:
    """The HTTP middleware that enforces the module's rules for the studio holding ``token``."""

    async def check(request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        client = request.client.host if request.client else None
        if not allow_remote and not is_loopback(client):
            return _refuse(403, "facesynth studio serves this computer only (start it with --allow-remote)")
        host = request.headers.get("host", "")
        if not allow_remote and not is_loopback(_host_name(host)):
            return _refuse(403, "facesynth studio answers to 127.0.0.1 and localhost only (Host refused)")
        origin = request.headers.get("origin")
        parts = _split(origin) if origin is not None else None
        if origin is not None and (parts is None or parts.netloc.lower() != host.lower()):
            return _refuse(403, "facesynth studio answers its own page only (cross-origin request refused)")
        # same-site is not enough: another server on this computer (another port) is the same site.
        if request.headers.get("sec-fetch-site", "none") not in ("same-origin", "none"):
            return _refuse(403, "facesynth studio answers its own page only (cross-site request refused)")
        path = request.url.path
        if path.startswith(PUBLIC_PREFIXES):
            return await call_next(request)
        name = cookie_name(host)
        given = _token_of(request, name)
        if given is None or not secrets.compare_digest(given.encode(), token.encode()):
            if path.startswith("/api/"):
                return _refuse(403, "facesynth studio: missing or wrong token (open the address it printed)")
            return HTMLResponse(
                "<h1>facesynth studio</h1><p>Open the address <code>facesynth studio</code> printed "
                "(it ends in <code>?token=...</code>).</p>",
                status_code=403,
            )
        if path == "/" and request.query_params.get(TOKEN_QUERY) == token:
            # The printed address was opened: the token goes into the cookie (the page's own
            # requests carry it from now on; the browser sends it with no other site's) and out
            # of the address bar and the history.
            response: Response = RedirectResponse("/", status_code=303)
        else:
            response = await call_next(request)
        if request.query_params.get(TOKEN_QUERY) == token and request.cookies.get(name) != token:
            response.set_cookie(name, token, httponly=True, samesite="strict", path="/")
        # Never inside another page's frame (clickjacking).
        response.headers["X-Frame-Options"] = "DENY"
        response.headers["Content-Security-Policy"] = "frame-ancestors 'none'"
        return response

    return check
