"""ASGI middleware of the API: a request id on every request, and no exception escaping the app.

- :class:`RequestId` takes the client's `X-Request-ID` (when it is a short token of safe
  characters) or makes one, keeps it in the request state for the error log lines
  (:func:`api.errors.request_id`) and returns it in the `X-Request-ID` response header.
- :class:`ErrorBoundary` answers an unexpected exception with the common 500 body as an ordinary
  response and logs it once. Starlette's own `ServerErrorMiddleware` answers and then re-raises, so
  uvicorn logs a second traceback and drops the keep-alive connection without `Connection: close`;
  nothing reaches it any more.
"""

from __future__ import annotations

import logging
import re
import uuid

from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.errors import request_id, unexpected_response

log = logging.getLogger("hushtune.api")

HEADER = b"x-request-id"

# Ids end up in log lines: a short token of characters that cannot forge a line or a field.
_SAFE_ID = re.compile(rb"[A-Za-z0-9._:+=/-]{1,128}")


class RequestId:
    """Give every HTTP request an id: the client's `X-Request-ID` if usable, else a new one."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        given = next((v for k, v in scope.get("headers", ()) if k == HEADER), None)
        rid = given.decode("ascii") if given is not None and _SAFE_ID.fullmatch(given) else uuid.uuid4().hex
        scope.setdefault("state", {})["request_id"] = rid

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = [(k, v) for k, v in message.get("headers", ()) if k.lower() != HEADER]
                message = {**message, "headers": [*headers, (HEADER, rid.encode("ascii"))]}
            await send(message)

        await self.app(scope, receive, send_with_id)


class ErrorBoundary:
    """Answer any exception from the app as a logged 500 instead of letting it reach the server.

    Before the response has started: the common 500 body (:func:`api.errors.unexpected_response`,
    one log record with the traceback). After it started (an event stream that failed midway):
    the failure is logged once; an event stream is then ended cleanly (a truncated stream is a
    valid one, and clients reconnect), any other body is left unfinished so that the server
    closes the connection, the only honest end of a response cut short.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = completed = event_stream = False

        async def tracking_send(message: Message) -> None:
            nonlocal started, completed, event_stream
            if message["type"] == "http.response.start":
                started = True
                event_stream = any(
                    k.lower() == b"content-type" and v.startswith(b"text/event-stream")
                    for k, v in message.get("headers", ())
                )
            elif message["type"] == "http.response.body" and not message.get("more_body", False):
                completed = True
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception as exc:
            request = Request(scope)
            if not started:
                await unexpected_response(request, exc)(scope, receive, send)
                return
            log.error(
                "%s %s request_id=%s: %s after the response started",
                request.method,
                request.url.path,
                request_id(request),
                type(exc).__name__,
                exc_info=exc,
            )
            if event_stream and not completed:
                await send({"type": "http.response.body", "body": b"", "more_body": False})
