"""An asynchronous study on a real Celery worker: the scheduler measures the fleet and replays exactly."""

from __future__ import annotations

from services.executors.celery_executor import CeleryExecutor
from services.store.db import Store
from services.store.models import Study
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from tests.studies.async_helpers import async_spec, check_replay

N = 16


def test_async_study_on_celery_measures_the_fleet(sqlite_store: Store, celery_fleet: str) -> None:
    ex = CeleryExecutor(celery_fleet, chunk_size=2, parallelism=7)
    try:
        assert ex.measure_capacity(timeout=2.0) == 1  # one worker of concurrency 1 (not the guess of 7)
        with sqlite_store.transaction(write=True) as s:
            sid = create_study(s, async_spec("async-celery", "pso", N)).id
        Scheduler(sqlite_store, ex, poll_interval_s=0.1).run(study_ids=[sid], until_idle=True)
    finally:
        ex.close()
    with sqlite_store.transaction() as s:
        st = s.get(Study, sid)
        assert st is not None and (st.status, st.n_done) == ("completed", N)
    check_replay(sqlite_store, sid)
