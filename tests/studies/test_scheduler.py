"""The scheduler loop on SQLite with the real local pool, the real simulator and real optimizers."""

from __future__ import annotations

import numpy as np
import pytest

import sim.cost
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Controller, Study
from services.studies.scheduler import Scheduler, trial_seed
from services.studies.service import cancel_study, pause_study, resume_study
from services.studies.testing import short_spec
from tests.studies.helpers import create as _create
from tests.studies.helpers import study as _study
from tests.studies.helpers import trials as _trials


def test_study_runs_exactly_its_budget_and_stores_the_best(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    sid = _create(sqlite_store, short_spec("budget", "random", n=13, batch=5))
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    trials = _trials(sqlite_store, sid)
    assert [t.number for t in trials] == list(range(13))
    assert [t.generation for t in trials] == [1] * 5 + [2] * 5 + [3] * 3
    assert all(t.status == "complete" and t.attempts == 1 for t in trials)
    study = _study(sqlite_store, sid)
    assert (study.status, study.stop_reason, study.n_complete, study.n_failed) == (
        "completed",
        "max_evaluations",
        13,
        0,
    )
    best = min(trials, key=lambda t: (t.cost, t.number))
    assert study.best_cost == best.cost and study.best_trial_id == best.id
    with sqlite_store.transaction() as s:
        ctrl = s.get(Controller, study.best_controller_id)
        assert ctrl is not None and ctrl.gains == best.gains and ctrl.source == "study"
    # The warm start is the first trial, and every stored cost equals its terms' sum (Eq. 17).
    assert trials[0].gains == study.warm_start_gains
    for t in trials:
        terms = [getattr(t, n) for n in sim.cost.TERM_NAMES]
        assert np.isclose(sum(terms), t.cost, rtol=1e-9, atol=1e-9)


def test_common_and_per_trial_seeding(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    spec = short_spec("seeds", "random", n=4, batch=4, turbulence={"enabled": True, "seeding": "per_trial"})
    sid = _create(sqlite_store, spec)
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    seeds = [t.seed for t in _trials(sqlite_store, sid)]
    assert seeds == [trial_seed(7, k, "per_trial") for k in range(4)]
    assert len(set(seeds)) == 4
    assert trial_seed(7, 3, "common") == 7


def test_target_cost_stops_early(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    spec = short_spec("target", "random", n=60, batch=4)
    spec["budget"] = {"max_evaluations": 60, "target_cost": 1e9}  # the first generation already reaches it
    sid = _create(sqlite_store, spec)
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    study = _study(sqlite_store, sid)
    assert study.stop_reason == "target_cost" and study.n_done == 4


def test_active_seconds_budget(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    spec = short_spec("wall", "random", n=10, batch=2)
    spec["budget"] = {"max_active_seconds": 0.5}
    sid = _create(sqlite_store, spec)
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    study = _study(sqlite_store, sid)
    assert study.stop_reason == "max_active_seconds"
    assert study.active_seconds >= 0.5 and study.n_done >= 2


def test_pause_resume_cancel(sqlite_store: Store, local_pool: LocalExecutor) -> None:
    sid = _create(sqlite_store, short_spec("ctl", "random", n=8, batch=4))
    with sqlite_store.transaction(write=True) as s:
        pause_study(s, sid)
        pause_study(s, sid)  # telling twice is harmless
    sched = Scheduler(sqlite_store, local_pool)
    assert sched.drive(sid) == "not_acquired"  # paused studies are not runnable
    with sqlite_store.transaction(write=True) as s:
        resume_study(s, sid)
    assert sched.drive(sid) == "completed"
    with sqlite_store.transaction(write=True) as s, pytest.raises(Exception, match="cannot be cancelled"):
        cancel_study(s, sid)
    sid2 = _create(sqlite_store, short_spec("cancel", "random", n=8, batch=4))
    with sqlite_store.transaction(write=True) as s:
        cancel_study(s, sid2)
    assert _study(sqlite_store, sid2).status == "cancelled"
    assert sched.drive(sid2) == "not_acquired"


def test_stop_request_pauses_and_the_same_study_resumes_identically(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    ref = _create(sqlite_store, short_spec("ref", "gwo", n=18, batch=6))
    assert Scheduler(sqlite_store, local_pool).drive(ref) == "completed"
    sid = _create(sqlite_store, short_spec("ref", "gwo", n=18, batch=6))
    stopped = {}

    def on_progress(p) -> None:  # type: ignore[no-untyped-def]
        if p.n_done >= 7 and not stopped:
            stopped["at"] = p.n_done
            sched.stop()

    sched = Scheduler(sqlite_store, local_pool, on_progress=on_progress, pause_on_stop=True)
    assert sched.drive(sid) == "stopped"
    assert _study(sqlite_store, sid).status == "paused"
    with sqlite_store.transaction(write=True) as s:
        resume_study(s, sid)
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    a, b = _trials(sqlite_store, ref), _trials(sqlite_store, sid)
    assert [(t.number, t.gains, t.cost) for t in a] == [(t.number, t.gains, t.cost) for t in b]


def test_invalid_optimizer_settings_fail_the_study_not_the_scheduler(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    # Submission refuses such settings now; a row stored before that check still reaches the
    # scheduler, which must fail that study with the reason and go on.
    sid = _create(sqlite_store, short_spec("bad", "pso", n=6, batch=3))
    with sqlite_store.transaction(write=True) as s:
        row = s.get(Study, sid)
        assert row is not None
        row.spec = {**row.spec, "settings": {"inertia": 5.0}}
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "failed"
    study = _study(sqlite_store, sid)
    assert study.status == "failed" and "inertia" in (study.error or "")


def test_wall_time_budget_replans_gwo_from_the_measured_rate(
    sqlite_store: Store, local_pool: LocalExecutor
) -> None:
    spec = short_spec("replan", "gwo", n=10, batch=6)
    spec["budget"] = {"max_active_seconds": 1.0}
    sid = _create(sqlite_store, spec)
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    study = _study(sqlite_store, sid)
    assert study.stop_reason == "max_active_seconds"
    # Without a re-plan GWO would plan 6,000 evaluations; the re-plan is what the second buys.
    from services.optimizers import restore

    opt = restore({"algorithm": "gwo", "settings": {"population": 6}}, study.optimizer_state)  # type: ignore[arg-type]
    assert study.n_done <= opt.plan < 6000, (opt.plan, study.n_done)
