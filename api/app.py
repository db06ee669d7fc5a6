"""The FastAPI application factory.

`create_app()` wires the settings, the database, the routers under `/api/v1`, the error bodies,
the request ids, the body-size cap, the event-stream slots, optional CORS and the dashboard. It
runs no work of its own: a scheduler (in-process under embedded `hushtune serve`, else
`hushtune scheduler`) flies the evaluations.
Tests call it with their own `Store`; `hushtune serve` calls it with the settings.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.routing import APIRoute

from api.errors import COMMON_RESPONSES, install_error_handlers
from api.limits import BodySizeLimit, StreamSlots
from api.middleware import ErrorBoundary, RequestId
from api.settings import ApiSettings, get_api_settings
from services.store.db import Store

log = logging.getLogger("hushtune.api")

API_PREFIX = "/api/v1"

DESCRIPTION = """
REST API of hushtune: submit noise-aware PID tuning studies, follow them, read their best
controllers and evaluate controllers on other missions.

Authenticate with `Authorization: Bearer <key>` (make a key with `hushtune apikey create`).
Reads need the `read` scope (unless the server enables public read), writes need `write`;
a study, campaign or controller can be changed only by the key that created it or an `admin` key.
Every error has the body `{"error": {"status", "code", "message", "fields": [...]}}`.
"""


def _operation_id(route: APIRoute) -> str:
    # Stable ids: the handler's name (unique across routers), not FastAPI's path-derived default.
    return route.name


def create_app(settings: ApiSettings | None = None, store: Store | None = None) -> FastAPI:
    """Build the application.

    Args:
        settings: API settings; default from the environment (`HUSHTUNE_*`).
        store: an open database handle; default one made from `settings.database_url` (which
            refuses a database whose schema is not at this code's migration head).

    Returns:
        The ASGI application.
    """
    from api.routes import (
        algorithms,
        campaigns,
        controllers,
        dashboard,
        docs,
        evaluations,
        missions,
        studies,
        system,
        trials,
    )
    from services.catalog import seed

    settings = settings or get_api_settings()
    own_store = store is None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if app.state.store is None:
            from services.store import open_store

            app.state.store = open_store(settings.database_url, pool_size=10)
        seed(app.state.store)
        try:
            yield
        finally:
            if own_store:
                app.state.store.dispose()

    app = FastAPI(
        title="hushtune",
        version="1.0.0",
        description=DESCRIPTION,
        lifespan=lifespan,
        generate_unique_id_function=_operation_id,
        docs_url=None,  # served by api.routes.docs from local files, not a CDN
        redoc_url=None,
        openapi_url="/openapi.json",
    )
    app.state.settings = settings
    app.state.store = store
    app.state.streams = StreamSlots(settings.api_max_streams_per_key)
    install_error_handlers(app)

    for module in (studies, trials, campaigns, controllers, evaluations, missions, algorithms):
        app.include_router(module.router, prefix=API_PREFIX, responses=COMMON_RESPONSES)
    app.include_router(system.router)
    app.include_router(dashboard.router)
    app.include_router(docs.router)

    # Each `add_middleware` wraps the ones before it. Innermost: every exception from a route
    # becomes an ordinary 500 (inside CORS, so that a browser can read it).
    app.add_middleware(ErrorBoundary)
    if settings.api_cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.api_cors_origins,
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "X-Request-ID"],
            expose_headers=["X-Request-ID", "Retry-After"],
        )
    # An oversized body is refused before anything else reads it.
    app.add_middleware(BodySizeLimit, max_bytes=settings.api_max_body_bytes)
    # Outermost, so that every answer, the 413 above included, carries the request id.
    app.add_middleware(RequestId)
    return app
