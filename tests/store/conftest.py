"""Fixtures: a migrated store on a fresh SQLite file or a fresh PostgreSQL database."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from services.store import Store
from services.store.testing import fresh_postgres_url, migrated_store, postgres_available


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def store(request: pytest.FixtureRequest, tmp_path) -> Iterator[Store]:  # type: ignore[no-untyped-def]
    if request.param == "sqlite":
        s = migrated_store(f"sqlite:///{tmp_path / 'store.db'}")
        yield s
        s.dispose()
        return
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    with fresh_postgres_url() as url:
        s = migrated_store(url)
        yield s
        s.dispose()
