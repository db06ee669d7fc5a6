"""Fixtures: a migrated store on a fresh SQLite file or a fresh PostgreSQL database."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from services.store import Store
from services.store.testing import backend_store


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def store(request: pytest.FixtureRequest, tmp_path) -> Iterator[Store]:  # type: ignore[no-untyped-def]
    with backend_store(request.param, tmp_path) as s:
        yield s
