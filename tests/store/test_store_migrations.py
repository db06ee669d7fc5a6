"""Alembic owns the schema: migrations and models agree, and startup refuses unknown schemas."""

from __future__ import annotations

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import text

from services.store import SchemaMismatch, Store, open_store
from services.store.migrate import current_revision, head_revision, upgrade
from services.store.models import ALL_TABLES, Base


def _diff(store: Store) -> list:
    with store.engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        return compare_metadata(ctx, Base.metadata)


def test_models_and_migrations_agree(store: Store) -> None:
    assert _diff(store) == []
    assert current_revision(store.engine) == head_revision()


def test_every_architecture_table_exists(store: Store) -> None:
    from sqlalchemy import inspect

    names = set(inspect(store.engine).get_table_names())
    required = {
        "studies",
        "trials",
        "controllers",
        "controller_evaluations",
        "missions",
        "api_keys",
        "campaigns",
    }
    assert required <= names
    assert set(ALL_TABLES) <= names


def test_blank_database_is_refused_with_the_fixing_command(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'blank.db'}"
    with pytest.raises(SchemaMismatch, match="hushtune db upgrade"):
        open_store(url)
    store = open_store(url, create_if_blank=True)
    assert current_revision(store.engine) == head_revision()


def test_unknown_revision_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'future.db'}"
    store = Store(url, check=False)
    upgrade(store.engine)
    with store.engine.begin() as conn:
        conn.execute(text("UPDATE alembic_version SET version_num = 'from_the_future'"))
    with pytest.raises(SchemaMismatch, match=r"from_the_future.*hushtune db upgrade"):
        open_store(url)


def test_sqlite_runs_in_wal_mode(tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = open_store(f"sqlite:///{tmp_path / 'wal.db'}", create_if_blank=True)
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1


def test_sqlite_readers_never_block_the_writer(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import threading
    import time

    from services.store.models import Mission

    store = open_store(f"sqlite:///{tmp_path / 'rw.db'}", create_if_blank=True)
    reader = Store(store.url)
    done = threading.Event()
    with reader.transaction() as r:
        assert r.query(Mission).count() == 0  # a dashboard read holds a snapshot open

        def write() -> None:
            with store.transaction(write=True) as w:
                w.add(Mission(name="m", waypoints=[{"x": 0, "y": 0, "z": 1}]))
            done.set()

        t0 = time.monotonic()
        threading.Thread(target=write).start()
        assert done.wait(10), "the writer was blocked by a reader"
        assert time.monotonic() - t0 < 5
        assert r.query(Mission).count() == 0  # the reader keeps its snapshot
    with reader.transaction() as r:
        assert r.query(Mission).count() == 1


def test_downgrade_to_base_and_upgrade_again(store: Store) -> None:
    from alembic import command
    from sqlalchemy import inspect

    from services.store.migrate import alembic_config

    cfg = alembic_config()
    with store.engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "base")
    assert set(inspect(store.engine).get_table_names()) <= {"alembic_version"}
    upgrade(store.engine)
    assert _diff(store) == []
