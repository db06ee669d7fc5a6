"""Migration 0003 moves the old runner's ``indicators`` into columns and flights, losing nothing."""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterator

import pytest
from alembic import command
from sqlalchemy import text

from services.store import Store
from services.store.migrate import alembic_config
from services.store.testing import backend_store

NOW = dt.datetime(2026, 12, 1, 12, 0, 0)


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def old_store(request: pytest.FixtureRequest, tmp_path) -> Iterator[Store]:  # type: ignore[no-untyped-def]
    """A database at revision 0002 (the schema the old runner wrote)."""

    def at_0002(url: str) -> Store:
        store = Store(url, check=False)
        _migrate(store, "upgrade", "0002_study_baseline")
        return store

    with backend_store(request.param, tmp_path, at_0002) as s:
        yield s


def _migrate(store: Store, direction: str, revision: str) -> None:
    cfg = alembic_config()
    with store.engine.begin() as conn:
        cfg.attributes["connection"] = conn
        getattr(command, direction)(cfg, revision)


def _legacy_rows(store: Store) -> None:
    import json

    with store.engine.begin() as conn:
        conn.execute(
            text("INSERT INTO controllers (id, name, description, source, gains, created_at) "
                 "VALUES (1, 'c', '', 'manual', :g, :t)"),
            {"g": json.dumps([1.0] * 15), "t": NOW},
        )  # fmt: skip
        rows = [
            (1, "complete", None, {"seeds": [4, 9], "mission": "unseen_test", "turbulence": True,
                                   "claimed_at": 1.0e9, "mean_spl_receivers_db": 61.5,
                                   "mean_waypoints_reached": 7.5,
                                   "per_seed": [{"seed": 4, "cost": 10.0, "abort_reason": None},
                                                {"seed": 9, "cost": 12.0, "abort_reason": "no_movement"}]}),
            (2, "failed", "KeyError: x", {"seeds": [0], "mission": "custom", "turbulence": False}),
            (3, "running", None, {"seeds": [5], "mission": "hop", "turbulence": False, "claimed_at": 1.0e9}),
        ]  # fmt: skip
        for eid, status, error, ind in rows:
            conn.execute(
                text("INSERT INTO controller_evaluations (id, controller_id, scenario, scenario_key, seed, "
                     "status, indicators, error, created_at, cost) VALUES (:id, 1, '{}', 'k', :seed, :st, "
                     ":ind, :err, :t, :cost)"),
                {"id": eid, "seed": ind["seeds"][0], "st": status, "ind": json.dumps(ind), "err": error,
                 "t": NOW, "cost": 11.0 if status == "complete" else None},
            )  # fmt: skip


def test_indicators_become_columns_and_flights(old_store: Store) -> None:
    _legacy_rows(old_store)
    _migrate(old_store, "upgrade", "0003_flights")
    with old_store.engine.connect() as conn:
        evs = conn.execute(
            text("SELECT id, status, seeds, mission, turbulence, mean_spl_receivers_db, "
                 "mean_waypoints_reached, cost, error FROM controller_evaluations ORDER BY id")
        ).all()  # fmt: skip
        flights = conn.execute(
            text("SELECT evaluation_id, number, seed, status, attempts, cost, abort_reason, error "
                 "FROM flights ORDER BY evaluation_id, number")
        ).all()  # fmt: skip
    import json

    seeds = [json.loads(e.seeds) if isinstance(e.seeds, str) else e.seeds for e in evs]
    assert seeds == [[4, 9], [0], [5]]
    assert [(e.status, e.mission, bool(e.turbulence)) for e in evs] == [
        ("complete", "unseen_test", True), ("failed", "custom", False), ("queued", "hop", False),
    ]  # fmt: skip
    assert evs[0].mean_spl_receivers_db == 61.5 and evs[0].mean_waypoints_reached == 7.5
    assert evs[0].cost == 11.0 and evs[1].error == "KeyError: x"  # results kept
    # A complete evaluation's flights are queued to store their trace and map, costs kept.
    assert [tuple(f) for f in flights] == [
        (1, 0, 4, "queued", 0, 10.0, None, None),
        (1, 1, 9, "queued", 0, 12.0, "no_movement", None),
        (2, 0, 0, "failed", 0, None, None, "KeyError: x"),
        (3, 0, 5, "queued", 0, None, None, None),
    ]


def test_downgrade_restores_the_indicators(old_store: Store) -> None:
    import json

    _legacy_rows(old_store)
    _migrate(old_store, "upgrade", "0003_flights")
    _migrate(old_store, "downgrade", "0002_study_baseline")
    with old_store.engine.connect() as conn:
        rows = conn.execute(text("SELECT id, indicators FROM controller_evaluations ORDER BY id")).all()
    ind = {r.id: json.loads(r.indicators) if isinstance(r.indicators, str) else r.indicators for r in rows}
    assert ind[1]["seeds"] == [4, 9] and ind[1]["mission"] == "unseen_test" and ind[1]["turbulence"] is True
    assert ind[1]["per_seed"] == [
        {"seed": 4, "cost": 10.0, "abort_reason": None},
        {"seed": 9, "cost": 12.0, "abort_reason": "no_movement"},
    ]
    assert ind[1]["mean_spl_receivers_db"] == 61.5 and ind[3]["seeds"] == [5]
