"""Fixtures of the API tests: a fresh SQLite database per test, the app, a client, API keys.

The schema comes from the real Alembic migrations, applied once to a template file that each test
copies (a copy is much faster than migrating again, and still gives every test its own database).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import ApiSettings
from services.keys import create_key
from services.store.db import Store, make_engine
from services.store.migrate import upgrade


@pytest.fixture(scope="session")
def template_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("template") / "template.db"
    engine = make_engine(f"sqlite:///{path}")
    upgrade(engine)
    engine.dispose()
    return path


@pytest.fixture
def db_url(tmp_path: Path, template_db: Path) -> str:
    path = tmp_path / "api.db"
    shutil.copy(template_db, path)
    return f"sqlite:///{path}"


@pytest.fixture
def store(db_url: str) -> Iterator[Store]:
    s = Store(db_url)
    yield s
    s.dispose()


@pytest.fixture
def settings(db_url: str) -> ApiSettings:
    return ApiSettings(database_url=db_url, api_sse_interval_s=0.05)


@pytest.fixture
def app(settings: ApiSettings, store: Store):
    return create_app(settings, store)


@pytest.fixture
def client(app) -> Iterator[TestClient]:
    with TestClient(app) as c:
        yield c


@dataclass
class Keys:
    """Authorization headers of the test keys (`owner` and `other` both have read and write)."""

    owner: dict[str, str]
    other: dict[str, str]
    reader: dict[str, str]
    admin: dict[str, str]
    writer_only: dict[str, str]
    raw: dict[str, str]
    ids: dict[str, int]


@pytest.fixture
def keys(store: Store) -> Keys:
    raw, ids = {}, {}
    for name, scopes in (
        ("owner", "read,write"),
        ("other", "read,write"),
        ("reader", "read"),
        ("admin", "admin"),
        ("writer_only", "write"),
    ):
        key, row = create_key(store, name, scopes)
        raw[name], ids[name] = key, row.id

    def h(name: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {raw[name]}"}

    return Keys(h("owner"), h("other"), h("reader"), h("admin"), h("writer_only"), raw, ids)


MINIMAL_SPEC = {
    "name": "demo",
    "algorithm": "gwo",
    "mission": "training_composite",
    "warm_start": "manual",
    "budget": {"max_evaluations": 30},
}
