"""Helpers for tests of code that uses the store (like ``optuna.testing``).

Each test gets its own SQLite file or its own PostgreSQL database, created
fresh and dropped afterwards, so tests never share state.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, text
from sqlalchemy.pool import NullPool

from services.store import Store
from services.store.migrate import upgrade

POSTGRES_ADMIN_URL = os.environ.get(
    "HUSHTUNE_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)


def postgres_available() -> bool:
    """Whether the test PostgreSQL server answers."""
    try:
        engine = create_engine(POSTGRES_ADMIN_URL, connect_args={"connect_timeout": 3})
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        engine.dispose()
        return True
    except Exception:
        return False


@contextmanager
def fresh_postgres_url(prefix: str = "hushtune_test") -> Iterator[str]:
    """Create ``<prefix>_<random>`` on the test server, yield its URL, drop it afterwards."""
    name = f"{prefix}_{secrets.token_hex(6)}"
    # NullPool: a fresh connection per statement, so dropping works after a server restart.
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    base = POSTGRES_ADMIN_URL.rsplit("/", 1)[0]
    try:
        yield f"{base}/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def migrated_store(url: str) -> Store:
    """A `Store` on ``url`` after applying every migration."""
    store = Store(url, check=False)
    upgrade(store.engine)
    return store


@contextmanager
def backend_store(
    backend: str, tmp_path: Path, build: Callable[[str], Store] | None = None
) -> Iterator[Store]:
    """A store on a fresh SQLite file or a fresh PostgreSQL database, disposed afterwards.

    Args:
        backend: ``"sqlite"`` or ``"postgresql"`` (the parametrization of the store fixtures).
        tmp_path: where the SQLite file goes.
        build: makes the store from its URL (default :func:`migrated_store`, at the head revision).
    """
    import pytest

    build = build or migrated_store
    if backend == "sqlite":
        url_cm: Any = nullcontext(f"sqlite:///{tmp_path / 'store.db'}")
    else:
        if not postgres_available():
            pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
        url_cm = fresh_postgres_url()
    with url_cm as url:
        store = build(url)
        try:
            yield store
        finally:
            store.dispose()
