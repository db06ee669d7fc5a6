"""Limits of the HTTP layer: the request body size cap (plain ASGI middleware) and event-stream slots.

The cap is enforced twice: a declared `Content-Length` above it is refused before the body is read,
and a chunked body is counted as it streams and cut off once it passes the cap. Either way the client
gets 413 with the common error body and nothing has been written (handlers only run on a complete
body). The connection stays usable: the server discards the unread rest of the body.

:class:`StreamSlots` counts the open event streams of each key (the quota
`api_max_streams_per_key`), and :class:`SlotStream` gives a slot back when its stream ends.
"""

from __future__ import annotations

import json
import threading
from collections.abc import AsyncIterable, Callable
from typing import Any

from starlette.exceptions import HTTPException
from starlette.responses import StreamingResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send


def _body_413(limit: int) -> bytes:
    return json.dumps(
        {
            "error": {
                "status": 413,
                "code": "payload_too_large",
                "message": f"request body larger than {limit} bytes",
                "fields": [],
            }
        }
    ).encode()


class BodySizeLimit:
    """Refuse request bodies above `max_bytes` with 413."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        if max_bytes <= 0:
            raise ValueError("max_bytes must be positive")
        self.app = app
        self.max_bytes = max_bytes

    async def _reject(self, send: Send) -> None:
        body = _body_413(self.max_bytes)
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.max_bytes:
                    await self._reject(send)
                    return
        received = 0
        started = False

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    raise _TooLarge(self.max_bytes)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except _TooLarge:
            if not started:
                await self._reject(send)


class _TooLarge(HTTPException):
    """Raised inside `receive` once the cap is passed.

    An `HTTPException` so that FastAPI's body parser re-raises it (it turns other exceptions into
    400) and the app's handler renders it as 413.
    """

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body larger than {limit} bytes")


class StreamSlots:
    """A per-holder count of open event streams in this process, capped at `per_holder`.

    A holder is an API key (or an anonymous client's address under public read). The count lives
    in the process because the streams do: each holds a connection and polls the database.
    Thread-safe: the route acquires in a worker thread, the stream releases on the event loop.
    """

    def __init__(self, per_holder: int) -> None:
        if per_holder <= 0:
            raise ValueError("per_holder must be positive")
        self.per_holder = per_holder
        self._open: dict[str, int] = {}
        self._lock = threading.Lock()

    def acquire(self, holder: str) -> bool:
        """Take a slot for `holder`; False when it already holds `per_holder`."""
        with self._lock:
            n = self._open.get(holder, 0)
            if n >= self.per_holder:
                return False
            self._open[holder] = n + 1
            return True

    def release(self, holder: str) -> None:
        """Give back a slot taken by :meth:`acquire`."""
        with self._lock:
            n = self._open.get(holder, 0) - 1
            if n > 0:
                self._open[holder] = n
            else:
                self._open.pop(holder, None)

    def held(self, holder: str) -> int:
        """Slots `holder` holds now."""
        with self._lock:
            return self._open.get(holder, 0)


class SlotStream(StreamingResponse):
    """A streaming response that gives its slot back however the stream ends.

    Released in `__call__`, which every returned response runs, rather than in the generator
    (whose cleanup never runs if the client leaves before the first chunk).
    """

    def __init__(self, content: AsyncIterable[str], *, release: Callable[[], None], **kwargs: Any) -> None:
        super().__init__(content, **kwargs)
        self._release = release

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._release()
