"""The full flow on PostgreSQL (a fresh database for this module) through a real uvicorn server."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import httpx
import pytest

from api.app import create_app
from api.settings import ApiSettings
from services.keys import create_key, revoke_key
from services.store.db import Store, make_engine
from services.store.migrate import upgrade
from tests.api.flow import run_flow
from tests.api.helpers import live_api

pytestmark = pytest.mark.integration

ADMIN = "postgresql://postgres@127.0.0.1:5432/test"


@pytest.fixture(scope="module")
def pg_url() -> Iterator[str]:
    psycopg = pytest.importorskip("psycopg")
    name = f"hushtune_api_{uuid.uuid4().hex[:8]}"
    try:
        with psycopg.connect(ADMIN, autocommit=True, connect_timeout=3) as conn:
            conn.execute(f"CREATE DATABASE {name}")
    except psycopg.OperationalError as exc:
        pytest.skip(f"PostgreSQL not reachable: {exc}")
    url = f"postgresql://postgres@127.0.0.1:5432/{name}"
    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    yield url
    with psycopg.connect(ADMIN, autocommit=True) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")


@pytest.fixture(scope="module")
def server(pg_url: str) -> Iterator[tuple[str, Store]]:
    store = Store(pg_url, pool_size=5)
    settings = ApiSettings(database_url=pg_url, api_sse_interval_s=0.1)
    app = create_app(settings, store)
    with live_api(app) as base:
        yield base, store
    store.dispose()


@pytest.mark.slow
def test_full_flow_postgres(server: tuple[str, Store]) -> None:
    base, store = server
    owner, _ = create_key(store, "pg-owner", "read,write")
    reader, _ = create_key(store, "pg-reader", "read")
    with httpx.Client(base_url=base, timeout=60.0) as http:
        run_flow(http, store, {"Authorization": f"Bearer {owner}"}, {"Authorization": f"Bearer {reader}"})


def test_auth_on_postgres(server: tuple[str, Store]) -> None:
    base, store = server
    key, row = create_key(store, "pg-temp", "read")
    h = {"Authorization": f"Bearer {key}"}
    with httpx.Client(base_url=base, timeout=30.0) as http:
        assert http.get("/api/v1/studies").status_code == 401
        assert http.get("/api/v1/studies", headers=h).status_code == 200
        assert http.post("/api/v1/studies", json={}, headers=h).status_code == 403
        revoke_key(store, str(row.id))
        assert http.get("/api/v1/studies", headers=h).status_code == 401
        assert http.get("/health").json()["database"] == "ok"
