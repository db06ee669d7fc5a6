"""The read layer (services.store.queries) and the results built on it, on SQLite and PostgreSQL.

Independent truths: numpy running minima and sorts over the same rows, and counts made by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hushtune.errors import ConflictError, NotFoundError
from hushtune.names import TERM_NAMES
from services.store import Store, queries
from services.store.models import ApiKey, Campaign, Controller, Mission, Study, Trial
from services.studies.convergence import convergence
from services.studies.results import (
    BASELINE_PENDING,
    NoCompletedTrial,
    best_against_baseline,
    study_progress,
)
from services.studies.service import StudyNotFound


def _fill(
    store: Store, costs: list[float | None], *, statuses: list[str] | None = None, status: str = "queued"
) -> int:
    with store.transaction(write=True) as s:
        st = Study(
            name="q",
            algorithm="random",
            spec={},
            scenario={},
            scenario_key="k",
            seed=0,
            batch_size=1,
            status=status,
            max_evaluations=len(costs) * 2,
            n_complete=sum(1 for c in costs if c is not None),
            active_seconds=10.0,
        )
        s.add(st)
        s.flush()
        s.add_all(
            Trial(
                study_id=st.id,
                number=i,
                generation=1,
                gains=[float(i)] * 15,
                seed=i,
                status=(statuses[i] if statuses else ("pending" if c is None else "complete")),
                cost=c,
                elapsed_s=float(i),
                **{t: (c / len(TERM_NAMES) if c is not None else None) for t in TERM_NAMES},
            )
            for i, c in enumerate(costs)
        )
        return st.id


def test_convergence_is_the_running_minimum(store: Store) -> None:
    rng = np.random.default_rng(0)
    costs = list(rng.random(300) * 100)
    sid = _fill(store, costs)
    with store.transaction() as s:
        curve = convergence(s, sid, "evaluations", points=5000)
        thin = convergence(s, sid, "evaluations", points=3)
    running = np.minimum.accumulate(costs)
    improved = [i for i in range(len(costs)) if i == 0 or costs[i] < running[i - 1]]
    assert [p.trial_number for p in curve.steps][: len(improved)] == improved
    assert [p.best_cost for p in curve.steps][: len(improved)] == [running[i] for i in improved]
    assert curve.improvements == len(improved) and curve.evaluations_done == 300
    assert curve.steps[-1].x == 300.0 and curve.steps[-1].best_cost == running[-1]
    assert len(thin.steps) == 3 and thin.steps[0] == curve.steps[0] and thin.steps[-1] == curve.steps[-1]
    with store.transaction() as s, pytest.raises(StudyNotFound):
        convergence(s, sid + 1000)


def test_trials_sort_filter_page_and_count(store: Store) -> None:
    costs: list[float | None] = [5.0, 1.0, 3.0, 1.0, 4.0, None]
    sid = _fill(store, costs, statuses=["complete", "complete", "failed", "complete", "complete", "running"])
    with store.transaction() as s:

        def numbers(**kw: object) -> list[int]:
            return [r.number for r in queries.list_trials(s, sid, fields=("number",), **kw)]  # type: ignore[arg-type]

        by_cost = numbers(sort="cost")
        worst = numbers(sort="-cost", limit=1)
        page = numbers(limit=2, offset=1)
        failed = numbers(filters=queries.TrialFilter(status="failed"))
        rows = queries.list_trials(s, sid, fields=("terms", "gains"), limit=1)
        counts = {st: queries.count_trials(s, sid, st) for st in ("pending", "running", "complete", "failed")}
        total = queries.count_trials(s, sid)
        missing = queries.count_trials(s, sid + 1000)
        best = queries.best_trial(s, sid)
        with pytest.raises(ValueError, match="status"):
            queries.status_in("done")
    # The unfinished trial has no cost and sorts last either way; ties by number.
    assert by_cost == [1, 3, 2, 4, 0, 5] and worst == [0] and page == [1, 2] and failed == [2]
    assert set(rows[0]._fields) == {"number", "gains", *TERM_NAMES}  # the number orders the page
    # `_fill` counts every costed trial as complete (the counters are the store's truth).
    assert counts == {"pending": 0, "running": 1, "complete": 5, "failed": 0} and total == 6
    assert missing is None
    assert best is not None and best.number == 1 and best.cost == 1.0  # the lowest, then lowest number


def test_study_listing_progress_and_unfinished_count(store: Store) -> None:
    sid = _fill(store, [2.0, 1.0])
    other = _fill(store, [3.0], status="completed")
    with store.transaction(write=True) as s:
        s.get(Study, sid).owner_key_id = None
    with store.transaction() as s:
        rows, total = queries.list_studies(s, status="queued")
        everything, n_all = queries.list_studies(s, limit=1)
        assert total == 1 and rows[0].id == sid and n_all == 2 and everything[0].id == other
        assert not hasattr(rows[0], "optimizer_state")  # listings leave the large columns out
        prog = study_progress(rows[0])
        done = study_progress(queries.get_study(s, other))
    assert prog.evaluations_done == 2 and prog.fraction == pytest.approx(0.5)
    assert prog.evaluations_per_s == pytest.approx(0.2) and prog.eta_seconds == pytest.approx(10.0)
    assert done.fraction == 1.0 and done.eta_seconds == 0.0


def test_catalog_campaign_key_and_metric_reads(store: Store) -> None:
    with store.transaction(write=True) as s:
        key = ApiKey(name="k", prefix="abcdef0123", key_hash="h" * 64, scopes=["read"])
        camp = Campaign(name="c", spec={})
        s.add_all([key, camp, Mission(name="hop", waypoints=[{"x": 0, "y": 0, "z": 5}])])
        s.flush()
        ctrl = Controller(name="ziegler-nichols", source="ziegler-nichols", gains=[1.0] * 15)
        s.add(ctrl)
        s.flush()
        ids = (key.id, camp.id, ctrl.id)
    sid = _fill(store, [2.0, None], status="running")
    with store.transaction(write=True) as s:
        s.get(Study, sid).campaign_id = ids[1]
        s.get(Study, sid).owner_key_id = ids[0]
    with store.transaction() as s:
        assert queries.ziegler_nichols_controller(s).id == ids[2]
        assert queries.find_controller(s, ids[2]).name == "ziegler-nichols"
        assert queries.find_controller(s, "ziegler-nichols").id == ids[2]
        assert queries.find_mission(s, "hop").name == "hop" and queries.find_mission(s, "nope") is None
        assert [r.id for r in queries.campaign_statuses(s, ids[1])] == [sid]
        assert queries.count_unfinished_studies(s, ids[0]) == 1
        assert [r.id for r in queries.keys_with_prefix(s, "abcdef0123")] == [ids[0]]
        assert [k.id for k in queries.find_keys(s, "k")] == [ids[0]]
        counts = queries.service_counts(s)
        queries.ping(s)
    assert counts.studies == {"running": 1} and counts.queue_depth == 1 and counts.trials_complete == 1
    assert counts.evaluations_per_s == pytest.approx(0.1)


def _baseline(cost: float) -> dict:
    terms = {t: cost / len(TERM_NAMES) for t in TERM_NAMES}
    return {
        "source": "warm_start",
        "gains": [0.5] * 15,
        "seed": 3,
        "evaluation": {"cost": cost, "terms": terms, "metrics": {"mission_time_s": 80.0}},
    }


def test_best_against_the_stored_baseline(store: Store) -> None:
    sid = _fill(store, [9.0, 4.0, 6.0])
    with store.transaction() as s:
        pending = best_against_baseline(s, sid)
    assert pending.baseline is None and pending.baseline_note == BASELINE_PENDING
    assert pending.baseline_status == "not_evaluated" and pending.trial_number == 1
    assert all(c.baseline is None and c.change_pct is None for c in pending.terms)
    with store.transaction(write=True) as s:
        s.get(Study, sid).baseline = _baseline(8.0)
    with store.transaction() as s:
        res = best_against_baseline(s, sid)
    total = res.terms[-1]
    assert (total.term, total.best, total.baseline) == ("total", 4.0, 8.0)
    assert total.change_pct == pytest.approx(-50.0)
    assert [c.term for c in res.terms[:-1]] == list(TERM_NAMES)
    assert math.isclose(sum(c.best for c in res.terms[:-1]), res.cost)
    assert res.baseline is not None and res.baseline.seed == 3 and res.baseline_note is None
    mt = next(c for c in res.metrics if c.term == "mission_time_s")
    assert mt.baseline == 80.0 and mt.best is None  # `_fill` stores no metrics


def test_best_needs_a_study_with_a_completed_trial(store: Store) -> None:
    sid = _fill(store, [None])
    with store.transaction() as s:
        with pytest.raises(NoCompletedTrial) as info:
            best_against_baseline(s, sid)
        assert isinstance(info.value, ConflictError)
        with pytest.raises(StudyNotFound) as missing:
            best_against_baseline(s, sid + 1000)
        assert isinstance(missing.value, NotFoundError)
