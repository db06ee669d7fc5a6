"""Engines, sessions and the one unit of work every database write goes through.

Contract:
- ``make_engine(url)`` works for SQLite and PostgreSQL (psycopg 3). SQLite runs
  in WAL mode so readers (the dashboard) never block the writer, with a busy
  timeout and ``BEGIN IMMEDIATE`` for write transactions, and one writer per
  process (a lock), so two writers never deadlock on a lock upgrade.
- ``Store.transaction(write=...)`` is the single home of the session
  lifecycle: commit on success, rollback on error, database errors wrapped in
  ``StoreError`` (``StoreUnavailable`` when the server cannot be reached),
  always closed. Objects returned from it are detached snapshots.
- ``check_schema(engine)`` refuses a database whose Alembic revision is not
  the one shipped with this code and names the command that fixes it.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from typing import Any

from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine
from sqlalchemy.exc import DBAPIError, IntegrityError, OperationalError, SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from services.settings import normalize_database_url


class StoreError(Exception):
    """Root of the store's errors: a database operation failed."""


class StoreUnavailable(StoreError):
    """The database could not be reached (server down or restarting); retry later."""


class StoreConflict(StoreError):
    """A write broke a unique or foreign-key constraint (a duplicate name, say)."""


class SchemaMismatch(StoreError):
    """The database schema is missing, older or newer than this code's migrations."""


def is_sqlite(url_or_engine: str | Engine) -> bool:
    """Whether a URL or engine points at SQLite."""
    name = url_or_engine.dialect.name if isinstance(url_or_engine, Engine) else url_or_engine.split(":", 1)[0]
    return name.startswith("sqlite")


def make_engine(url: str, *, echo: bool = False, pool_size: int = 5) -> Engine:
    """Create an engine for ``url`` with the settings each backend needs.

    Args:
        url: SQLAlchemy URL (``sqlite:///path`` or ``postgresql://...``).
        echo: log SQL statements.
        pool_size: PostgreSQL connection pool size.

    Returns:
        The engine; SQLite connections are in WAL mode with foreign keys on.
    """
    url = normalize_database_url(url)
    if is_sqlite(url):
        engine = create_engine(
            url,
            echo=echo,
            connect_args={"check_same_thread": False, "timeout": 60.0},
        )

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
            # Let SQLAlchemy, not pysqlite, emit BEGIN (pysqlite's implicit transactions
            # would defeat BEGIN IMMEDIATE); see the SQLAlchemy SQLite dialect notes.
            dbapi_conn.isolation_level = None
            cur = dbapi_conn.cursor()
            if ":memory:" not in url and url not in ("sqlite://", "sqlite:///"):
                cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=60000")
            cur.close()

        @event.listens_for(engine, "begin")
        def _sqlite_begin(conn: Any) -> None:
            immediate = conn.get_execution_options().get("hushtune_write", False)
            conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

        return engine
    return create_engine(
        url,
        echo=echo,
        pool_pre_ping=True,  # survives a server restart: stale connections are replaced
        pool_size=pool_size,
        max_overflow=pool_size,
        pool_recycle=1800,
        # NOTE: no server-side prepared statements. psycopg prepares a statement after 5 uses,
        # and PostgreSQL then switches to a generic plan, which for the trials-by-status
        # lookups went from under 1 ms to ~40 ms on 100,000 trials (measured by the API benchmark).
        connect_args={"prepare_threshold": None} if url.startswith("postgresql+psycopg") else {},
    )


_WRITE_LOCKS: dict[str, threading.RLock] = {}
_WRITE_LOCKS_GUARD = threading.Lock()


def _sqlite_write_lock(url: str) -> threading.RLock:
    """One writer per SQLite file per process, shared by every `Store` on that URL."""
    with _WRITE_LOCKS_GUARD:
        return _WRITE_LOCKS.setdefault(url, threading.RLock())


def _is_disconnect(exc: BaseException) -> bool:
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return True
    return isinstance(exc, OperationalError)


class Store:
    """A database handle: engine, session factory and the unit of work.

    Args:
        url: SQLAlchemy URL.
        check: refuse to open a database whose schema does not match (see ``check_schema``).
    """

    def __init__(self, url: str, *, check: bool = True, pool_size: int = 5) -> None:
        self.url = normalize_database_url(url)
        self.engine = make_engine(self.url, pool_size=pool_size)
        self.sqlite = is_sqlite(self.engine)
        self.sessions = sessionmaker(self.engine, expire_on_commit=False)
        self._write_lock = _sqlite_write_lock(self.url) if self.sqlite else None
        if check:
            check_schema(self.engine)

    @contextmanager
    def transaction(self, *, write: bool = False) -> Iterator[Session]:
        """One unit of work: commit on success, rollback on error, always close.

        Args:
            write: the transaction writes; on SQLite it takes the process write lock
                and ``BEGIN IMMEDIATE`` so that it never fails on a lock upgrade.

        Raises:
            StoreUnavailable: the database server could not be reached.
            StoreConflict: a constraint was violated.
            StoreError: any other database error.
        """
        lock = self._write_lock if write else None
        if lock is not None:
            lock.acquire()
        session = self.sessions()
        try:
            if write and self.sqlite:
                session.connection(execution_options={"hushtune_write": True})
            yield session
            session.commit()
        except SQLAlchemyError as exc:
            _safe_rollback(session)
            if _is_disconnect(exc):
                raise StoreUnavailable(str(exc).splitlines()[0]) from exc
            if isinstance(exc, IntegrityError):
                raise StoreConflict(str(exc).splitlines()[0]) from exc
            raise StoreError(str(exc).splitlines()[0]) from exc
        except BaseException:
            _safe_rollback(session)
            raise
        finally:
            session.close()
            if lock is not None:
                lock.release()

    def dispose(self) -> None:
        """Close every pooled connection (call before fork or at exit)."""
        self.engine.dispose()


def _safe_rollback(session: Session) -> None:
    with suppress(SQLAlchemyError):
        session.rollback()


def check_schema(engine: Engine) -> None:
    """Raise ``SchemaMismatch`` unless the database is at this code's migration head.

    Raises:
        SchemaMismatch: with a message naming ``hushtune db upgrade``.
        StoreUnavailable: the database cannot be reached.
    """
    from services.store.migrate import current_revision, head_revision

    try:
        current = current_revision(engine)
    except OperationalError as exc:
        raise StoreUnavailable(f"cannot reach the database: {str(exc).splitlines()[0]}") from exc
    head = head_revision()
    if current == head:
        return
    url = engine.url.render_as_string(hide_password=True)
    if current is None:
        raise SchemaMismatch(f"database {url} has no hushtune schema; run `hushtune db upgrade --db {url}`")
    raise SchemaMismatch(
        f"database {url} is at schema revision {current!r}, this code expects {head!r}; "
        f"run `hushtune db upgrade --db {url}` (or upgrade hushtune if the database is newer)"
    )
