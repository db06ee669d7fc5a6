"""The evaluation cache on real studies: real simulator, real executors, real databases.

The study below is GWO with the paper's ``a`` schedule planned for 12 evaluations but given 30:
from generation 2 on ``a = 0``, so every wolf sits on the leaders' mean (one point per
generation, the same one while the leaders stay). The truths the tests check against do not
come from the cache: which trials repeat an earlier one is read off the stored gains, a copied
result is compared with the simulator flying the same gains again, and what was simulated is
what the executor itself counted (``Executor.items_submitted``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.executors.base import Executor
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Trial
from services.store.testing import migrated_store
from services.studies.records import RESULT_COLUMNS
from services.studies.results import study_progress
from services.studies.scheduler import Scheduler
from services.studies.service import resume_study
from services.studies.testing import short_spec
from sim.engine import evaluate
from sim.params import Scenario
from tests.studies.helpers import create as _create
from tests.studies.helpers import study as _study
from tests.studies.helpers import trials as _trials

N = 30
CALM = {"enabled": False, "seeding": "common"}
SCENARIOS = {
    "calm": CALM,
    "calm-per-trial-seeds": {"enabled": False, "seeding": "per_trial"},
    "turbulence-common-seed": {"enabled": True, "seeding": "common"},
}


def _spec(name: str, turbulence: dict[str, Any]) -> dict[str, Any]:
    settings = {"population": 6, "a_schedule": "paper", "planned_evaluations": 12}
    return short_spec(name, "gwo", n=N, batch=6, settings=settings, turbulence=turbulence)


def _first_of_each_gain_set(trials: list[Trial]) -> dict[int, Trial]:
    """Trial number -> the earliest trial with exactly its gains (itself when it is the first)."""
    first: dict[bytes, Trial] = {}
    out = {}
    for t in trials:
        out[t.number] = first.setdefault(np.asarray(t.gains, dtype=np.float64).tobytes(), t)
    return out


@pytest.fixture(params=["local", pytest.param("celery", marks=[pytest.mark.integration, pytest.mark.slow])])
def executor(request: pytest.FixtureRequest, local_pool: LocalExecutor) -> Iterator[Executor]:
    """The embedded pool, or the Celery executor with a real ``hushtune worker``."""
    if request.param == "local":
        yield local_pool
        return
    from services.executors.celery_executor import CeleryExecutor

    ex = CeleryExecutor(request.getfixturevalue("celery_fleet"), chunk_size=2, parallelism=2)
    yield ex
    ex.close()


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_a_repeat_takes_the_stored_result_is_flagged_and_is_never_dispatched(
    sqlite_store: Store, executor: Executor, scenario: str
) -> None:
    sid = _create(sqlite_store, _spec(scenario, SCENARIOS[scenario]))
    sent = executor.items_submitted
    assert Scheduler(sqlite_store, executor).drive(sid) == "completed"
    sent = executor.items_submitted - sent
    trials, study = _trials(sqlite_store, sid), _study(sqlite_store, sid)
    assert len(trials) == N and all(t.status == "complete" for t in trials)
    first = _first_of_each_gain_set(trials)
    repeats = [t for t in trials if first[t.number] is not t]
    # Both kinds are exercised: repeats within their own generation and of an earlier one.
    assert any(first[t.number].generation == t.generation for t in repeats)
    assert any(first[t.number].generation < t.generation for t in repeats)
    for t in trials:
        origin = first[t.number]
        assert t.cached_from == (None if origin is t else origin.id), t.number
    for t in repeats:
        origin = first[t.number]
        assert [getattr(t, c) for c in RESULT_COLUMNS] == [getattr(origin, c) for c in RESULT_COLUMNS]
        assert (t.attempts, t.worker, t.eval_wall_time_s, t.task_id) == (0, None, None, None)
    # What the executor simulated: each gain set once (the baseline, the warm start on trial 0's
    # seed, took trial 0's result instead of flying again).
    assert sent == len(trials) - len(repeats)
    assert study.baseline is not None and study.baseline["evaluation"]["cost"] == trials[0].cost
    assert (study.n_complete, study.n_cached) == (N, len(repeats))
    progress = study_progress(study)
    assert (progress.evaluations_done, progress.simulations) == (N, N - len(repeats))
    # The simulator agrees with every copy, bit for bit, each flown with its own seed.
    sc = Scenario.from_dict(study.scenario)
    again = evaluate(np.array([t.gains for t in repeats]), sc, [t.seed for t in repeats])
    assert [e.cost for e in again] == [t.cost for t in repeats]
    assert [e.terms["noise"] for e in again] == [t.noise for t in repeats]


def test_per_trial_turbulence_seeds_never_hit(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    sid = _create(sqlite_store, _spec("per-trial", {"enabled": True, "seeding": "per_trial"}))
    sent = local_pool.items_submitted
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    trials, study = _trials(sqlite_store, sid), _study(sqlite_store, sid)
    first = _first_of_each_gain_set(trials)
    # The same gains, asked again and again, each flown through its own gusts.
    assert sum(first[t.number] is not t for t in trials) >= 20
    assert all(t.cached_from is None and t.attempts == 1 for t in trials)
    assert len({t.seed for t in trials}) == N
    assert local_pool.items_submitted - sent == N + 1  # and the baseline on its own
    assert study.n_cached == 0 and study_progress(study).simulations == N


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_resumed_study_rebuilds_the_cache_and_hits_as_an_uninterrupted_one(
    backend: str, request: pytest.FixtureRequest, tmp_path: Path, local_pool: LocalExecutor
) -> None:
    url = f"sqlite:///{tmp_path / 'resume.db'}" if backend == "sqlite" else request.getfixturevalue("pg_url")
    store = migrated_store(url) if backend == "sqlite" else Store(url)
    try:
        ref = _create(store, _spec("ref", CALM))
        assert Scheduler(store, local_pool).drive(ref) == "completed"
        sid = _create(store, _spec("resumed", CALM))
        stopped: dict[str, int] = {}

        def on_progress(p) -> None:  # type: ignore[no-untyped-def]
            if p.n_done >= 12 and not stopped:
                stopped["at"] = p.n_done
                first.stop()

        first = Scheduler(store, local_pool, on_progress=on_progress, pause_on_stop=True)
        assert first.drive(sid) == "stopped"
        with store.transaction(write=True) as s:
            resume_study(s, sid)
        sent = local_pool.items_submitted
        assert Scheduler(store, local_pool).drive(sid) == "completed"  # a new scheduler: a new cache
        sent = local_pool.items_submitted - sent
        a, b = _trials(store, ref), _trials(store, sid)
        assert [(t.number, t.gains, t.cost, t.cached_from is None) for t in a] == [
            (t.number, t.gains, t.cost, t.cached_from is None) for t in b
        ]
        by_id = {t.id: t for t in b}
        after = [t for t in b if t.number >= stopped["at"]]
        # After the resume, repeats hit trials stored before it, and nothing of theirs was simulated.
        assert any(t.cached_from is not None and by_id[t.cached_from].number < stopped["at"] for t in after)
        assert sent == sum(t.cached_from is None for t in after)
        assert _study(store, sid).n_cached == _study(store, ref).n_cached > 0
    finally:
        store.dispose()


def test_simulations_are_reported_beside_evaluations_in_the_cli_and_rest(
    sqlite_store: Store, sqlite_url: str, local_pool: LocalExecutor, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    from fastapi.testclient import TestClient

    from api.app import create_app
    from api.settings import ApiSettings
    from services.cli import main
    from services.keys import create_key

    sid = _create(sqlite_store, _spec("shown", CALM))
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    hits = sum(t.cached_from is not None for t in _trials(sqlite_store, sid))
    assert hits > 0
    assert main(["studies", "show", str(sid), "--db", sqlite_url, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert (shown["evaluations"], shown["simulations"]) == (N, N - hits)
    assert main(["studies", "show", str(sid), "--db", sqlite_url]) == 0
    assert f"simulations: {N - hits}" in capsys.readouterr().out
    reader, _ = create_key(sqlite_store, "reader", "read")
    app = create_app(ApiSettings(database_url=sqlite_url), sqlite_store)
    with TestClient(app) as client:
        headers = {"Authorization": f"Bearer {reader}"}
        progress = client.get(f"/api/v1/studies/{sid}", headers=headers).json()["progress"]
        assert (progress["evaluations_done"], progress["simulations"]) == (N, N - hits)
        query = "fields=number,cached_from&limit=100"
        rows = client.get(f"/api/v1/studies/{sid}/trials?{query}", headers=headers).json()["data"]
        assert sum(r["cached_from"] is not None for r in rows) == hits
        one = next(t for t in _trials(sqlite_store, sid) if t.cached_from is not None)
        full = client.get(f"/api/v1/trials/{one.id}", headers=headers)
        assert full.status_code == 200, full.text
        assert full.json()["cached_from"] == one.cached_from
