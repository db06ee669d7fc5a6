"""Fixtures of the jobs tests: a migrated store on SQLite or PostgreSQL, and a controller."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from services.store import Store
from services.store.models import Controller
from services.store.testing import backend_store


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def store(request: pytest.FixtureRequest, tmp_path) -> Iterator[Store]:  # type: ignore[no-untyped-def]
    with backend_store(request.param, tmp_path) as s:
        yield s


def add_controller(store: Store, gains: list[float] | None = None, name: str = "manual") -> int:
    """A controller row with ``gains`` (default: the manual gains); returns its id."""
    from sim.gains import named_gains

    with store.transaction(write=True) as s:
        row = Controller(name=name, source="manual", gains=gains or [float(g) for g in named_gains("manual")])
        s.add(row)
        s.flush()
        return row.id
