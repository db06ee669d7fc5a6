"""Scenario-set studies end to end: real simulator, real local pool, real SQLite database.

Truths the tests check against do not come from the code under test: every stored per-scenario
cost is compared with ``sim.engine.evaluate`` flying that gain set on that scenario and seed
alone, the trial cost with ``sim.risk`` applied to those, and what was dispatched (and when) is
what the real executor was handed, recorded by a pass-through wrapper.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pytest
from sqlalchemy import func, select

from hushtune.errors import FieldError
from services.executors.base import Executor, Item, Outcome
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Study, Trial
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import HOP, short_spec
from sim.engine import evaluate
from sim.params import Scenario
from sim.risk import Risk, aggregate
from sim.scenario_set import SET_KEY

N = 24
TRAIN_SEEDS = [0, 1, 2, 3]
HELDOUT_SEEDS = [100, 101, 102]


class Recording(Executor):
    """The real executor, passed through; each submit is recorded with the study's progress then."""

    def __init__(self, inner: Executor, store: Store) -> None:
        super().__init__(inner.chunk_size, inner.parallelism)
        self.inner, self.store = inner, store
        self.submits: list[tuple[list[int], list[str], int]] = []  # (seeds listed, keys, trials complete)

    def submit(
        self,
        scenario: dict[str, Any],
        items: Sequence[Item],
        chunk_size: int | None = None,
        *,
        product: str = "evaluation",
    ) -> dict[str, str]:
        seeds = [s for e in scenario[SET_KEY]["entries"] for s in e["seeds"]] if SET_KEY in scenario else []
        with self.store.transaction() as s:
            done = s.scalar(select(func.count()).select_from(Trial).where(Trial.status == "complete")) or 0
        self.submits.append((seeds, [k for k, _, _ in items], int(done)))
        return self.inner.submit(scenario, items, chunk_size, product=product)

    def poll(self, timeout: float) -> list[Outcome]:
        return self.inner.poll(timeout)

    def forget(self, task_ids: Iterable[str]) -> None:
        self.inner.forget(task_ids)

    @property
    def outstanding(self) -> int:
        return self.inner.outstanding

    @property
    def ready(self) -> bool:
        return self.inner.ready


def _spec(name: str, *, crn: bool = True, **scenarios: Any) -> dict[str, Any]:
    # GWO with a = 0 from generation 2 on: the wolves repeat points, so the cache has hits to take.
    settings = {"population": 6, "a_schedule": "paper", "planned_evaluations": 12}
    sets = {
        "entries": [{"seeds": TRAIN_SEEDS}],
        "aggregate": "cvar",
        "alpha": 0.75,
        "common_random_numbers": crn,
        "heldout": {"generate": {"seeds": len(HELDOUT_SEEDS), "first_seed": HELDOUT_SEEDS[0]}},
        **scenarios,
    }
    return short_spec(
        name,
        "gwo",
        n=N,
        batch=6,
        settings=settings,
        mission=HOP,
        turbulence={"enabled": True, "intensity": "moderate"},
        scenarios=sets,
    )


def _drive(store: Store, executor: Executor, spec: dict[str, Any]) -> tuple[Study, list[Trial]]:
    with store.transaction(write=True) as s:
        sid = create_study(s, spec).id
    assert Scheduler(store, executor, poll_interval_s=0.05).drive(sid) == "completed"
    with store.transaction() as s:
        study = s.get(Study, sid)
        rows = list(s.scalars(select(Trial).where(Trial.study_id == sid).order_by(Trial.number)))
        for t in rows:
            _ = t.scenario_results  # load the deferred column before the session closes
        assert study is not None
        return study, rows


def _scenario(study: Study, which: str = "train") -> Scenario:
    return Scenario.from_dict(study.scenario_set[which]["entries"][0]["scenario"])


def test_a_study_over_a_scenario_set(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    rec = Recording(local_pool, sqlite_store)
    study, rows = _drive(sqlite_store, rec, _spec("robust"))
    risk = Risk("cvar", alpha=0.75)
    scen = _scenario(study)
    assert study.n_done == N and all(t.status == "complete" for t in rows)
    # One outcome per trial, each with its per-scenario decomposition; common random numbers.
    assert {t.seed for t in rows} == {7}
    gains = np.array([t.gains for t in rows])
    truth = [evaluate(gains, scen, [k] * len(rows)) for k in TRAIN_SEEDS]
    for i, t in enumerate(rows):
        assert [r["seed"] for r in t.scenario_results] == TRAIN_SEEDS
        costs = [truth[j][i].cost for j in range(len(TRAIN_SEEDS))]
        assert [r["cost"] for r in t.scenario_results] == costs
        assert t.cost == aggregate(costs, risk)
    # Deterministic (common random numbers): repeated gain sets are cache hits, with their decomposition.
    cached = [t for t in rows if t.cached_from is not None]
    assert study.n_cached == len(cached) > 0
    by_id = {t.id: t for t in rows}
    assert all(t.scenario_results == by_id[t.cached_from].scenario_results for t in cached)
    # Held-out: dispatched once, after the last trial was complete, on the best gains.
    held = [
        (seeds, keys, done)
        for seeds, keys, done in rec.submits
        if any(k.startswith("heldout:") for k in keys)
    ]
    assert len(held) == 1 and held[0][0] == HELDOUT_SEEDS and held[0][2] == N
    assert rec.submits[-1] == held[0]
    assert all(seeds == TRAIN_SEEDS for seeds, keys, _ in rec.submits if keys[0].startswith("trial:"))
    best = by_id[study.best_trial_id]
    assert study.heldout["trial_id"] == best.id and study.heldout["gains"] == best.gains
    hcosts = [
        evaluate(np.asarray(best.gains)[None], _scenario(study, "heldout"), [k])[0].cost
        for k in HELDOUT_SEEDS
    ]
    assert [r["cost"] for r in study.heldout["evaluation"]["scenarios"]] == hcosts
    assert study.heldout["summary"]["worst"] == max(hcosts)
    assert study.heldout["summary"]["mean"] == aggregate(hcosts, Risk("mean"))


def test_without_common_random_numbers_there_is_no_cache(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    study, rows = _drive(sqlite_store, local_pool, _spec("per-trial", crn=False, heldout=None))
    assert study.n_cached == 0 and study.heldout is None
    assert len({t.seed for t in rows}) == N  # per-trial seeds
    repeats = len(rows) - len({np.asarray(t.gains).tobytes() for t in rows})
    assert repeats > 0  # the same gains were asked again, and flown again on other gusts
    t = rows[5]
    seeds = [r["seed"] for r in t.scenario_results]
    assert seeds != TRAIN_SEEDS
    assert [r["cost"] for r in t.scenario_results] == [
        evaluate(np.asarray(t.gains)[None], _scenario(study), [k])[0].cost for k in seeds
    ]


def test_a_study_without_scenarios_stores_no_set(sqlite_store: Store) -> None:
    with sqlite_store.transaction(write=True) as s:
        study = create_study(s, short_spec("plain", "random", n=4))
        assert study.scenario_set is None and study.spec["scenarios"] is None


BAD: list[tuple[Any, str, str]] = [
    ({"entries": [{}], "aggregate": "quantile"}, "scenarios", "needs q"),
    ({"entries": [{}], "alpha": 0.5}, "scenarios", "alpha is the level"),
    ({"entries": [{}], "generate": {"seeds": 2}}, "scenarios", "not both"),
    ({"generate": {"seeds": 0}}, "scenarios.generate.seeds", "greater than or equal to 1"),
    (
        {"generate": {"seeds": 200, "missions": ["unseen_test", "training_composite"]}},
        "scenarios",
        "at most 256",
    ),
    ([{"seeds": []}], "scenarios.entries.0.seeds", "at least 1"),
    ([{}, {"wind": {"speed_m_s": 5}}], "scenarios.entries.1.wind", "realistic physics preset"),
    ([{"mission": "nowhere"}], "scenarios.entries.0.mission", "unknown mission"),
    ({"generate": {"seeds": 2, "missions": ["nowhere"]}}, "scenarios.generate.missions", "unknown mission"),
    (
        [{"physics": {"preset": "realistic", "settings": {"idle_rpm": -1}}}],
        "scenarios.entries.0.physics.settings.idle_rpm",
        "must be in",
    ),
    ([{"turbulence": "strong"}], "scenarios.entries.0.turbulence", "'off', 'light', 'moderate' or 'severe'"),
    (
        {"entries": [{}], "heldout": {"entries": [{"mission": "nowhere"}]}},
        "scenarios.heldout.entries.0.mission",
        "unknown mission",
    ),
]


@pytest.mark.parametrize(("scenarios", "field", "reason"), BAD)
def test_bad_scenario_sets_are_refused_before_a_row_exists(
    sqlite_store: Store, scenarios: Any, field: str, reason: str
) -> None:
    with pytest.raises(FieldError) as err, sqlite_store.transaction(write=True) as s:
        create_study(s, short_spec("bad", "random", n=4, scenarios=scenarios))
    assert err.value.field == field and reason in err.value.reason
    with sqlite_store.transaction() as s:
        assert s.scalar(select(func.count()).select_from(Study)) == 0


def test_a_set_lists_its_own_seeds(sqlite_store: Store) -> None:
    spec = short_spec(
        "bad", "random", n=4, scenarios=[{}], turbulence={"enabled": True, "seeding": "per_trial"}
    )
    with pytest.raises(FieldError) as err, sqlite_store.transaction(write=True) as s:
        create_study(s, spec)
    assert err.value.field == "turbulence.seeding" and "common_random_numbers" in err.value.reason


def test_without_common_random_numbers_a_calm_set_is_still_deterministic(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    # No entry has turbulence: every seed is ignored, so the gains alone fix the result.
    spec = _spec("calm", crn=False, heldout=None, entries=[{"turbulence": "off", "seeds": [0, 1]}])
    study, rows = _drive(sqlite_store, local_pool, spec)
    cached = [t for t in rows if t.cached_from is not None]
    assert study.n_cached == len(cached) > 0
    by_id = {t.id: t for t in rows}
    assert all(t.cost == by_id[t.cached_from].cost for t in cached)


def test_tune_still_resumes_a_study_stored_before_scenario_sets(sqlite_store: Store) -> None:
    from services.studies.service import find_resumable
    from services.studies.spec import parse_spec

    spec = short_spec("old", "random", n=4)
    with sqlite_store.transaction(write=True) as s:
        study = create_study(s, spec)
        study.spec = {k: v for k, v in study.spec.items() if k != "scenarios"}  # as stored before 0009
    with sqlite_store.transaction() as s:
        found = find_resumable(s, parse_spec(spec))
        assert found is not None and found.id == study.id
        assert find_resumable(s, parse_spec({**spec, "scenarios": [{}]})) is None
