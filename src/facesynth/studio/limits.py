"""Request bodies are capped while they arrive, not after: a 500 MB upload is refused at its
``Content-Length`` (or, sent in chunks, as soon as it passes the cap), before the server has
received, parsed or spooled it."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

__all__ = ["BodyLimit"]

Scope = dict[str, Any]
Message = dict[str, Any]


class _TooLarge(BaseException):
    """Raised from ``receive`` past the cap. A BaseException: the framework turns an Exception
    raised while it parses a body into its own 400, and this must reach the middleware."""


class BodyLimit:
    """ASGI middleware: a request whose body exceeds ``limit_for(method, path)`` bytes gets a
    413 with ``{"error": message}``; the rest of its body is never read."""

    def __init__(self, app: Any, limit_for: Callable[[str, str], tuple[int, str]]) -> None:
        self.app = app
        self.limit_for = limit_for

    async def __call__(
        self, scope: Scope, receive: Callable[[], Any], send: Callable[[Message], Any]
    ) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit, what = self.limit_for(scope["method"], scope["path"])
        message = f"{what}: larger than {limit // (1024 * 1024)} MB"
        length = dict(scope.get("headers") or []).get(b"content-length")
        try:
            declared = int(length) if length is not None else None
        except ValueError:
            declared = None
        if declared is not None and declared > limit:
            await _refuse(send, message)
            return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            msg: Message = await receive()
            if msg["type"] == "http.request":
                received += len(msg.get("body", b""))
                if received > limit:
                    raise _TooLarge
            return msg

        async def tracked_send(msg: Message) -> None:
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
            await send(msg)

        try:
            await self.app(scope, limited_receive, tracked_send)
        except _TooLarge:
            if not started:
                await _refuse(send, message)
        except BaseExceptionGroup as group:  # raised through a task group (a BaseHTTPMiddleware)
            if group.subgroup(_TooLarge) is None:
                raise
            if not started:
                await _refuse(send, message)


async def _refuse(send: Callable[[Message], Any], message: str) -> None:
    body = json.dumps({"error": message}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": 413,
            # The connection closes after the answer: the server reads no more of the body.
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
