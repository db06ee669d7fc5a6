"""A trial whose evaluation raises is retried, then recorded failed with its error; the study goes on."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Study, Trial
from services.studies.scheduler import Scheduler, trial_seed
from services.studies.service import create_study
from services.studies.testing import short_spec
from worker.evaluate import FAULT_ENV


@pytest.mark.fault
def test_raising_trial_is_retried_then_failed_and_the_study_completes(
    sqlite_store: Store, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = short_spec("faulty", "gwo", n=12, batch=6, turbulence={"enabled": False, "seeding": "per_trial"})
    bad_number = 3
    monkeypatch.setenv(FAULT_ENV, str(trial_seed(spec["seed"], bad_number, "per_trial")))
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, spec).id
    with LocalExecutor(workers=1, chunk_size=3) as ex:  # spawned after setenv: its workers inject the fault
        assert Scheduler(sqlite_store, ex, max_attempts=3).drive(sid) == "completed"
    with sqlite_store.transaction() as s:
        trials = list(s.scalars(select(Trial).where(Trial.study_id == sid).order_by(Trial.number)))
        study = s.get(Study, sid)
        assert study is not None
        assert [t.number for t in trials] == list(range(12))
        bad = trials[bad_number]
        assert bad.status == "failed" and bad.failures == 3 and bad.attempts == 3
        assert "InjectedFault" in (bad.error or "") and bad.cost == spec.get("failure_penalty", 1e6)
        others = [t for t in trials if t.number != bad_number]
        # Its chunk-mates were retried alone and completed: one bad candidate fails only itself.
        assert all(t.status == "complete" for t in others)
        assert (study.status, study.n_complete, study.n_failed) == ("completed", 11, 1)
        assert study.best_cost == min(t.cost for t in others)
