"""One error body for every failure the API returns.

Every 4xx/5xx response has the shape of :class:`ErrorBody`::

    {"error": {"status": 422, "code": "validation_error",
               "message": "budget.max_evaluations: Input should be greater than 0",
               "fields": [{"field": "budget.max_evaluations", "location": "body",
                           "reason": "Input should be greater than 0", "type": "greater_than"}]}}

so that clients need one parser, and a 422 always names the failing field. Handlers raise
:class:`ApiError` (or one of its subclasses); the exception handlers registered by
:func:`install_error_handlers` turn it, FastAPI's validation errors and Starlette's HTTP errors into
this body. Database outages become 503, never a 500 with a traceback.

The services' errors (the ``hushtune.errors`` family) are translated here and nowhere else:
``FieldError`` -> 422 naming its ``field`` (located in the body unless the route said otherwise
with :func:`located`), ``NotFoundError`` -> 404, ``ConflictError`` -> 409, ``QuotaExceeded``
(``TooManyStudies``, ``TooManyEvaluations``) -> 429 with ``Retry-After``, any other
``HushtuneError`` -> 400; the store's ``StoreConflict`` -> 409, ``StoreUnavailable`` -> 503.

Every error is an ordinary response, so the connection stays usable (uvicorn drops a keep-alive
connection when an exception escapes the application). Each 5xx writes one log line to
``hushtune.api`` naming the request id (``X-Request-ID``, :mod:`api.middleware`): a 503 one
warning, a 500 one error with its traceback; 4xx answers are the client's and are not logged here.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from hushtune import errors as domain
from hushtune.limits import printable
from services.store.db import StoreConflict, StoreError, StoreUnavailable

log = logging.getLogger("hushtune.api")


class FieldError(BaseModel):
    """One failing input field."""

    field: str = Field(description="Dotted path of the field, e.g. `budget.max_evaluations`.")
    location: str = Field(description="Where the field was: body, query, path or header.")
    reason: str = Field(description="Why it was rejected.")
    type: str | None = Field(default=None, description="Machine-readable error type.")


class ErrorDetail(BaseModel):
    """What went wrong, for humans (`message`) and programs (`code`, `fields`)."""

    status: int
    code: str
    message: str
    fields: list[FieldError] = Field(default_factory=list)


class ErrorBody(BaseModel):
    """The body of every error response."""

    error: ErrorDetail


class ApiError(Exception):
    """An expected failure with an HTTP status; rendered as an :class:`ErrorBody`."""

    status: int = 400
    code: str = "bad_request"

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        location: str = "body",
        status: int | None = None,
        code: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        if status is not None:
            self.status = status
        if code is not None:
            self.code = code
        self.fields = [FieldError(field=field, location=location, reason=message)] if field else []
        self.headers = headers


class Unauthorized(ApiError):
    status = 401
    code = "unauthorized"

    def __init__(self, message: str = "a valid API key is required (Authorization: Bearer ...)") -> None:
        super().__init__(message, headers={"WWW-Authenticate": "Bearer"})


class Forbidden(ApiError):
    status = 403
    code = "forbidden"


class NotFound(ApiError):
    status = 404
    code = "not_found"


class Conflict(ApiError):
    status = 409
    code = "conflict"


class TooMany(ApiError):
    status = 429
    code = "too_many_requests"


class Unprocessable(ApiError):
    status = 422
    code = "validation_error"


class ServiceUnavailable(ApiError):
    status = 503
    code = "unavailable"


def _json_safe(value: Any) -> Any:
    """Drop what JSON cannot carry (NaN, inf, exceptions in pydantic `ctx`) from error details."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


_UNION_TAGS = frozenset(
    {"str", "int", "float", "bool", "none", "list", "dict", "tagged-union", "constrained-str"}
)


def field_errors(errors: Sequence[dict[str, Any]]) -> list[FieldError]:
    """Translate pydantic error dicts into :class:`FieldError`, naming fields with dotted paths.

    Args:
        errors: `RequestValidationError.errors()` or `ValidationError.errors()`.

    Returns:
        One entry per error; `location` is the first element of `loc` when it is one of
        body/query/path/header/cookie, else `body`.
    """
    out = []
    for err in errors:
        loc = [str(p) for p in err.get("loc", ())]
        location = "body"
        if loc and loc[0] in ("body", "query", "path", "header", "cookie"):
            location = loc.pop(0)
        # Union members add their tag to the path (`SearchBox`, `literal['bounded','wide']`,
        # `function-after[...]`); drop them so the path names the field itself.
        loc = [p for p in loc if not ("[" in p or "(" in p or p[:1].isupper() or p in _UNION_TAGS)]
        # A key of the request (`{"gains": {"\n": 1}}`) is part of the path: keep messages one line.
        loc = [printable(p) for p in loc]
        field = ".".join(loc) if loc else location
        reason = str(err.get("msg", "invalid value")).removeprefix("Value error, ")
        if err.get("type") == "json_invalid":
            # `loc` holds the character position, not a field.
            pos = loc[0] if loc else "?"
            field = "body"
            reason = f"malformed JSON at character {pos}: " + str(
                _json_safe((err.get("ctx") or {}).get("error", reason))
            )
        out.append(FieldError(field=field, location=location, reason=reason, type=err.get("type")))
    return out


def error_response(
    status: int,
    code: str,
    message: str,
    fields: list[FieldError] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    """Build a JSON response with the common error body."""
    body = ErrorBody(error=ErrorDetail(status=status, code=code, message=message, fields=fields or []))
    return JSONResponse(status_code=status, content=body.model_dump(), headers=headers)


def validation_response(errors: Sequence[dict[str, Any]]) -> JSONResponse:
    """A 422 naming every failing field; the message names the first."""
    fields = field_errors(errors)
    # The message names the most specific failure: a validator's reason over a union member that
    # merely did not match, and a deeper field over its parent.
    ranked = sorted(fields, key=lambda f: (f.type != "value_error", -f.field.count(".")))
    first = ranked[0] if ranked else None
    message = f"{first.field}: {first.reason}" if first else "invalid request"
    return error_response(422, "validation_error", message, ranked)


_STATUS_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    406: "not_acceptable",
    409: "conflict",
    413: "payload_too_large",
    415: "unsupported_media_type",
    422: "validation_error",
    429: "too_many_requests",
    503: "unavailable",
}


def request_id(request: Request) -> str:
    """The id of the request (set by :class:`api.middleware.RequestId`; ``-`` without it)."""
    return str(getattr(request.state, "request_id", "-"))


def _where(request: Request) -> str:
    # NOTE: the method and path only, never headers or the query: the Authorization header
    # carries the key.
    return f"{request.method} {request.url.path} request_id={request_id(request)}"


def store_response(request: Request, exc: StoreError) -> JSONResponse:
    """The answer to a database failure: 409 for a constraint, 503 for an outage, else 500."""
    if isinstance(exc, StoreConflict):
        return error_response(409, "conflict", "the request conflicts with stored data (a duplicate name?)")
    if isinstance(exc, StoreUnavailable):
        log.warning("503 %s: database unavailable: %s", _where(request), exc)
        return error_response(
            503, "unavailable", "the database is unavailable; retry later", headers={"Retry-After": "5"}
        )
    return unexpected_response(request, exc)


def unexpected_response(request: Request, exc: BaseException) -> JSONResponse:
    """A 500 for a failure nobody expected, logged once with its traceback."""
    log.error("500 %s: unexpected %s", _where(request), type(exc).__name__, exc_info=exc)
    return error_response(500, "internal_error", "internal error")


def _retry_after(request: Request) -> int | None:
    settings = getattr(request.app.state, "settings", None)
    return getattr(settings, "api_retry_after_s", None)


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers that render every error with :class:`ErrorBody`.

    The handler of unexpected exceptions is the last resort of Starlette's
    ``ServerErrorMiddleware``, which re-raises after answering (and so makes the server log a
    second traceback and drop the connection); :class:`api.middleware.ErrorBoundary` answers them
    first, as ordinary responses.
    """

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> JSONResponse:
        return error_response(exc.status, exc.code, exc.message, exc.fields, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return validation_response(exc.errors())

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _STATUS_CODES.get(exc.status_code, "error")
        message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
        return error_response(exc.status_code, code, message, headers=getattr(exc, "headers", None))

    @app.exception_handler(domain.HushtuneError)
    async def _domain(request: Request, exc: domain.HushtuneError) -> JSONResponse:
        return domain_response(exc, retry_after_s=_retry_after(request))

    @app.exception_handler(StoreError)
    async def _store(request: Request, exc: StoreError) -> JSONResponse:
        return store_response(request, exc)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        if isinstance(exc, StoreError):
            return store_response(request, exc)
        return unexpected_response(request, exc)


class LocatedFieldError(domain.FieldError):
    """A ``FieldError`` on a field the request carried outside its body (see :func:`located`)."""

    def __init__(self, field: str, reason: str, location: str) -> None:
        super().__init__(field, reason)
        self.location = location


@contextmanager
def located(location: str, *fields: str) -> Iterator[None]:
    """Say where the request carried ``fields`` (``"query"``, ``"path"``, ``"header"``).

    A ``FieldError`` raised inside the block on one of ``fields`` (or below one, ``seed.0``) is
    answered as located there; every other error passes unchanged to the one mapping below.
    """
    try:
        yield
    except LocatedFieldError:
        raise
    except domain.FieldError as exc:
        if exc.field.split(".", 1)[0] in fields:
            raise LocatedFieldError(exc.field, exc.reason, location) from None
        raise


def domain_response(
    exc: domain.HushtuneError, *, location: str | None = None, retry_after_s: int | None = None
) -> JSONResponse:
    """The HTTP answer to an error of the services (see the module docstring).

    Args:
        location: where a ``FieldError``'s field was (default: its own, see :func:`located`, else body).
        retry_after_s: the ``Retry-After`` of a 429 (a ``QuotaExceeded``).
    """
    message = str(exc)
    if isinstance(exc, domain.FieldError):
        where = location or getattr(exc, "location", None) or "body"
        field = FieldError(field=exc.field or "body", location=where, reason=exc.reason, type="value_error")
        return error_response(422, "validation_error", message, [field])
    if isinstance(exc, domain.NotFoundError):
        return error_response(404, "not_found", message)
    if isinstance(exc, domain.ConflictError):
        named = getattr(exc, "field", None)
        fields = [FieldError(field=named, location="body", reason=message)] if named else []
        return error_response(409, "conflict", message, fields)
    if isinstance(exc, domain.QuotaExceeded):
        headers = {"Retry-After": str(retry_after_s)} if retry_after_s is not None else None
        return error_response(429, "too_many_requests", message, headers=headers)
    return error_response(400, "bad_request", message)


# Responses every router documents, so that the OpenAPI schema describes the real error bodies
# (FastAPI would otherwise advertise its own `HTTPValidationError` shape for 422).
COMMON_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorBody, "description": "Bad request"},
    401: {"model": ErrorBody, "description": "Missing, unknown or revoked API key"},
    403: {"model": ErrorBody, "description": "The key lacks the scope or does not own the resource"},
    404: {"model": ErrorBody, "description": "No such resource"},
    409: {"model": ErrorBody, "description": "The transition makes no sense in the current state"},
    413: {"model": ErrorBody, "description": "Request body too large"},
    422: {"model": ErrorBody, "description": "Invalid input; `fields` names each failing field"},
    429: {
        "model": ErrorBody,
        "description": "A quota of this key is reached (unfinished studies, counting every study of a "
        "campaign; unfinished controller evaluations; open event streams); retry after `Retry-After` seconds",
        "headers": {
            "Retry-After": {"description": "Seconds to wait before retrying.", "schema": {"type": "integer"}}
        },
    },
    503: {"model": ErrorBody, "description": "Database unavailable; retry after `Retry-After` seconds"},
}
