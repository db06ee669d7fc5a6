"""Kill -9 the scheduler mid-study, start a new one: the trials equal an uninterrupted run's.

For every algorithm with a fixed seed: a reference study runs uninterrupted;
a twin study (same spec) is driven by real ``hushtune scheduler`` processes,
each SIGKILLed (with its process pool) in the middle of a generation, until a
last one finishes it. The final sequences (numbers, gains, costs) must be equal.
"""

from __future__ import annotations

import pytest
from sqlalchemy import select

from services.executors.local import LocalExecutor
from services.optimizers import ALGORITHMS
from services.store.models import Study, Trial
from services.store.testing import migrated_store
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import short_spec
from tests.studies.helpers import kill_schedulers_until_done

N, BATCH = 18, 6


def _spec(name: str, algorithm: str) -> dict:
    spec = short_spec(name, algorithm, n=N, batch=BATCH)
    spec["mission"] = "training_composite"  # ~50 ms per evaluation: a generation lasts long enough to kill
    return spec


def _baseline(store, sid: int) -> dict:  # type: ignore[no-untyped-def]
    """The stored baseline without its timing (the only field that may differ between runs)."""
    with store.transaction() as s:
        study = s.get(Study, sid)
        base = dict(study.baseline or {})
    base["evaluation"] = {k: v for k, v in base.get("evaluation", {}).items() if k != "wall_time_s"}
    return base


def _sequence(store, sid: int) -> list[tuple]:  # type: ignore[no-untyped-def]
    with store.transaction() as s:
        rows = s.scalars(select(Trial).where(Trial.study_id == sid).order_by(Trial.number))
        return [(t.number, t.status, t.gains, t.cost) for t in rows]


@pytest.mark.fault
@pytest.mark.slow
def test_killed_scheduler_resumes_every_algorithm_identically(tmp_path, local_pool: LocalExecutor) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'kill.db'}"
    store = migrated_store(url)
    with store.transaction(write=True) as s:
        victims = {alg: create_study(s, _spec(f"victim-{alg}", alg)).id for alg in ALGORITHMS}
    killed: dict[str, int] = {}
    open_ids = kill_schedulers_until_done(
        store, url, victims, chunk_size=2, log=tmp_path / "scheduler.log", deadline_s=240,
        # Mid-study and mid-generation: some of generation 2 done, not all of it.
        kill_when=lambda st: st.status == "running" and BATCH + 2 <= st.n_done < 2 * BATCH,
        on_kill=lambda alg, st: killed.__setitem__(alg, st.n_done),
    )  # fmt: skip
    assert not open_ids, (tmp_path / "scheduler.log").read_text()[-3000:]

    with store.transaction(write=True) as s:
        refs = {alg: create_study(s, _spec(f"ref-{alg}", alg)).id for alg in ALGORITHMS}
    sched = Scheduler(store, local_pool)
    for alg in ALGORITHMS:
        assert sched.drive(refs[alg]) == "completed"

    for alg in ALGORITHMS:
        a, b = _sequence(store, refs[alg]), _sequence(store, victims[alg])
        assert len(b) == N and [t[0] for t in b] == list(range(N)), alg
        assert a == b, f"{alg}: resumed sequence differs from the uninterrupted run"
        base = _baseline(store, victims[alg])
        assert base["evaluation"] and base == _baseline(store, refs[alg]), alg
    # Every algorithm was killed in the middle of a generation at least once.
    assert set(killed) == set(ALGORITHMS), killed
