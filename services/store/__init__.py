"""The study database: tables (``models``), sessions and unit of work (``db``), migrations
(``migrate``) and read queries for the API and the CLI (``queries``).

``open_store(url)`` is the one way a process opens the database: it refuses a
schema it does not know and names ``hushtune db upgrade``; with
``create_if_blank`` (embedded use) a brand-new database is migrated first.
"""

from __future__ import annotations

from services.store.db import SchemaMismatch, Store, StoreError, StoreUnavailable, check_schema, make_engine


def open_store(url: str, *, create_if_blank: bool = False, pool_size: int = 5) -> Store:
    """Open the database at ``url`` and check its schema.

    Args:
        url: SQLAlchemy URL.
        create_if_blank: migrate a database that has no tables at all (a new SQLite
            file or an empty PostgreSQL database) instead of refusing it.

    Raises:
        SchemaMismatch: the schema is not this code's (message names ``hushtune db upgrade``).
        StoreUnavailable: the database cannot be reached.
    """
    from sqlalchemy.exc import InterfaceError, OperationalError

    store = Store(url, check=False, pool_size=pool_size)
    if create_if_blank:
        from services.store.migrate import is_blank, upgrade

        try:
            if is_blank(store.engine):
                upgrade(store.engine)
        except (OperationalError, InterfaceError) as exc:
            # The same error check_schema gives: a server down, a file that cannot be created.
            store.dispose()
            reason = str(exc.orig or exc).splitlines()[0]
            raise StoreUnavailable(f"cannot reach the database: {reason}") from exc
    check_schema(store.engine)
    return store


__all__ = [
    "SchemaMismatch",
    "Store",
    "StoreError",
    "StoreUnavailable",
    "check_schema",
    "make_engine",
    "open_store",
]
