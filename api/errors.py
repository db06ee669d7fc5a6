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
``FieldError`` -> 422 naming its ``field``, ``NotFoundError`` -> 404, ``ConflictError`` -> 409,
``TooManyStudies`` -> 429, any other ``HushtuneError`` -> 400.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from hushtune import errors as domain
from hushtune.limits import printable
from services.store.db import StoreConflict, StoreUnavailable
from services.studies.service import TooManyStudies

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


_UNION_TAGS = frozenset({"str", "int", "float", "bool", "none", "list", "dict", "tagged-union"})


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


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers that render every error with :class:`ErrorBody`."""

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
        return domain_response(exc)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        if isinstance(exc, StoreConflict):
            return error_response(
                409, "conflict", "the request conflicts with stored data (a duplicate name?)"
            )
        if isinstance(exc, StoreUnavailable):
            log.warning("database unavailable on %s %s: %s", request.method, request.url.path, exc)
            return error_response(503, "unavailable", "the database is unavailable; retry later")
        # NOTE: the path only, never headers: the Authorization header carries the key.
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return error_response(500, "internal_error", "internal error")


def domain_response(exc: domain.HushtuneError) -> JSONResponse:
    """The HTTP answer to an error of the services (see the module docstring)."""
    message = str(exc)
    if isinstance(exc, domain.FieldError):
        field = FieldError(field=exc.field or "body", location="body", reason=exc.reason, type="value_error")
        return error_response(422, "validation_error", message, [field])
    if isinstance(exc, domain.NotFoundError):
        return error_response(404, "not_found", message)
    if isinstance(exc, domain.ConflictError):
        named = getattr(exc, "field", None)
        fields = [FieldError(field=named, location="body", reason=message)] if named else []
        return error_response(409, "conflict", message, fields)
    if isinstance(exc, TooManyStudies):
        return error_response(429, "too_many_requests", message)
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
    429: {"model": ErrorBody, "description": "Too many unfinished studies for this key"},
    503: {"model": ErrorBody, "description": "Database unavailable"},
}
