"""Fixtures of the jobs tests: a migrated store on SQLite or PostgreSQL, and a controller."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from services.store import Store
from services.store.models import Controller
from services.store.testing import fresh_postgres_url, migrated_store, postgres_available


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def store(request: pytest.FixtureRequest, tmp_path) -> Iterator[Store]:  # type: ignore[no-untyped-def]
    if request.param == "sqlite":
        s = migrated_store(f"sqlite:///{tmp_path / 'jobs.db'}")
        yield s
        s.dispose()
        return
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    with fresh_postgres_url() as url:
        s = migrated_store(url)
        yield s
        s.dispose()


def add_controller(store: Store, gains: list[float] | None = None, name: str = "manual") -> int:
    """A controller row with ``gains`` (default: the manual gains); returns its id."""
    from sim.gains import named_gains

    with store.transaction(write=True) as s:
        row = Controller(name=name, source="manual", gains=gains or [float(g) for g in named_gains("manual")])
        s.add(row)
        s.flush()
        return row.id
