"""Our own fuzzer on SQLite and PostgreSQL: no 5xx, the corrupted field named, no row from a refused request.

Two seeded, bounded runs per backend (``tests/api/fuzzing.py`` says what is generated and checked):
one corrupts a single field of a valid request at a time (integer edges of the column types, NUL and
other control characters, lone surrogates, long strings, NaN/Infinity tokens, deep nesting, wrong
types), the other is a schemathesis stateful run following the links between operations. The
number of requests fuzzed per backend is printed (``-s``); ``benchmarks/fuzz.py`` runs longer.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, seed, settings

from api.app import create_app
from api.settings import ApiSettings
from services.keys import create_key
from services.store.db import Store
from services.store.testing import backend_store
from tests.api.fuzzing import (
    BODIES,
    Fuzzer,
    Request,
    names_field,
    requests,
    reset_database,
    row_counts,
    run_stateful,
    sweep,
)

BODY_EXAMPLES = 100
STATEFUL_EXAMPLES = 6
STATEFUL_STEPS = 5


@dataclass
class Env:
    client: TestClient
    store: Store
    headers: dict[str, str]


@pytest.fixture(params=["sqlite", "postgresql"])
def env(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Env]:
    """The app on a fresh, migrated SQLite file or PostgreSQL database, with an admin key."""
    with backend_store(request.param, tmp_path) as store:
        key, _ = create_key(store, "fuzz", "admin")
        app = create_app(ApiSettings(database_url=store.url, api_sse_interval_s=0.05), store)
        with TestClient(app, raise_server_exceptions=False) as client:
            yield Env(client, store, {"Authorization": f"Bearer {key}"})


def test_the_valid_bodies_are_accepted(env: Env) -> None:
    """Each base body is valid, so a refusal of a corrupted one is due to the corruption."""
    for name, (url, body) in BODIES.items():
        r = env.client.post(url, json=body, headers=env.headers)
        assert r.status_code in (201, 202), (name, r.text)
    reset_database(env.store)
    assert row_counts(env.store)["studies"] == 0


def test_the_field_rule_cannot_be_fooled() -> None:
    assert names_field("settings.population", "settings.population")
    assert names_field("seeds", "seeds.0")  # a list validated whole
    assert not names_field("settings", "settings.population")  # the object, not its key
    assert not names_field("mission", "settings.population")
    assert not names_field("body", "name")
    assert not names_field("turbulence.settings", "turbulence.settings.min_altitude_ft")
    assert names_field("studies.0.settings.population", "studies.0.settings.population")
    assert not names_field("studies.0.settings", "studies.0.settings.population")


@pytest.mark.slow
def test_one_corrupted_field_at_a_time(env: Env, capsys: pytest.CaptureFixture[str]) -> None:
    fuzzer = Fuzzer(env.client, env.store, env.headers)

    @seed(20_260_113)
    @settings(
        max_examples=BODY_EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck)
    )
    @given(req=requests())
    def run(req: Request) -> None:
        fuzzer.send(req)

    run()
    with capsys.disabled():
        print(
            f"\n[fuzz] {env.store.engine.dialect.name}: {fuzzer.sent} corrupted requests, "
            f"{len(fuzzer.failures)} failures"
        )
    assert fuzzer.sent >= BODY_EXAMPLES
    assert not fuzzer.failures, "\n".join(fuzzer.failures[:20])


@pytest.mark.slow
def test_stateful_runs_follow_the_links(env: Env, capsys: pytest.CaptureFixture[str]) -> None:
    sent, failures = run_stateful(
        env.client,
        env.store,
        env.headers,
        max_examples=STATEFUL_EXAMPLES,
        steps=STATEFUL_STEPS,
        reset=lambda: reset_database(env.store),
    )
    with capsys.disabled():
        print(f"\n[fuzz] {env.store.engine.dialect.name}: {sent} stateful requests, {len(failures)} failures")
    assert sent >= STATEFUL_EXAMPLES
    assert not failures, "\n".join(failures[:20])


@pytest.mark.slow
def test_sweep_every_field_with_the_edges_of_its_type(env: Env, capsys: pytest.CaptureFixture[str]) -> None:
    fuzzer = Fuzzer(env.client, env.store, env.headers)
    for req in sweep():
        fuzzer.send(req)
    with capsys.disabled():
        name = env.store.engine.dialect.name
        print(f"\n[fuzz] {name}: {fuzzer.sent} swept requests, {len(fuzzer.failures)} failures")
    assert fuzzer.sent > 300
    assert not fuzzer.failures, "\n".join(fuzzer.failures[:20])
