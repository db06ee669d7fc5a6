"""Work sources share the scheduler's executor: routed by key prefix, never forgotten by a study."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from sqlalchemy import select

from services.executors.base import Executor, Outcome
from services.executors.inprocess import HOLD, InProcessExecutor
from services.executors.source import WorkSource
from services.store import Store
from services.store.models import Trial
from services.studies.scheduler import Scheduler
from services.studies.service import create_study, resume_study
from services.studies.testing import HOVER, short_spec


def _scenario() -> dict:
    from sim.missions import Mission
    from sim.params import Scenario

    return Scenario.default().replace(mission=Mission.from_waypoints(HOVER)).to_dict()


def _gains() -> list[float]:
    from sim.gains import named_gains

    return [float(g) for g in named_gains("manual")]


class ListSource:
    """A tiny work source over an in-memory queue (a real one claims rows from the database)."""

    prefix = "job:"

    def __init__(self, n: int, on_dispatch: Callable[[int], None] | None = None) -> None:
        self.queued = [(f"job:{i}", _gains(), 40 + i) for i in range(n)]
        self.sent: dict[str, str] = {}
        self.accepted: dict[str, Outcome] = {}
        self.dispatches = 0
        self.on_dispatch = on_dispatch

    def dispatch(self, executor: Executor) -> None:
        self.dispatches += 1
        if self.on_dispatch is not None:
            self.on_dispatch(self.dispatches)
        if self.queued:
            self.sent.update(executor.submit(_scenario(), self.queued, 1))
            self.queued = []

    def accept(self, outcomes: list[Outcome]) -> None:
        for out in outcomes:
            assert out.key.startswith(self.prefix), out.key
            self.accepted.setdefault(out.key, out)  # idempotent: the first outcome stays


def _create(store: Store, spec: dict) -> int:
    with store.transaction(write=True) as s:
        return create_study(s, spec).id


def _trials(store: Store, sid: int) -> list[Trial]:
    with store.transaction() as s:
        return list(s.scalars(select(Trial).where(Trial.study_id == sid).order_by(Trial.number)))


def test_outcomes_are_routed_to_their_source_by_prefix(sqlite_store: Store) -> None:
    from worker.evaluate import evaluate_payload

    ex = InProcessExecutor(chunk_size=3)
    # Every trial is held until the source is dispatched again (its second dispatch or later), so
    # the study can only finish if dispatch also happens while a generation is in flight.
    ex.script_if(lambda item: item[0].startswith("trial:"), HOLD)

    def release_held(n: int) -> None:
        if n >= 2:
            for task in ex.sent:
                if task.fate is HOLD:
                    ex.release(task.task_id)

    src = ListSource(3, release_held)
    assert isinstance(src, WorkSource)
    sid = _create(sqlite_store, short_spec("routed", "random", n=6, batch=3))
    assert Scheduler(sqlite_store, ex, sources=[src]).drive(sid) == "completed"
    assert sorted(src.accepted) == ["job:0", "job:1", "job:2"]
    direct = evaluate_payload(_scenario(), [g for _, g, _ in ListSource(3).queued], [40, 41, 42])
    for i, ref in enumerate(direct):
        got = dict(src.accepted[f"job:{i}"].result or {})
        got.pop("wall_time_s"), ref.pop("wall_time_s")
        assert got == ref
    assert src.dispatches >= 2
    trials = _trials(sqlite_store, sid)
    assert [t.status for t in trials] == ["complete"] * 6


def test_a_study_forgets_only_its_own_tasks(sqlite_store: Store) -> None:
    ex = InProcessExecutor(chunk_size=2)
    ex.script("job:0", HOLD)  # the source's task stays in flight through the whole study
    src = ListSource(1)
    sid = _create(sqlite_store, short_spec("forget", "random", n=8, batch=4))

    def on_progress(p) -> None:  # type: ignore[no-untyped-def]
        if p.n_done >= 2:
            sched.stop()  # pause mid-generation: the scheduler forgets its in-flight trials

    sched = Scheduler(sqlite_store, ex, sources=[src], on_progress=on_progress, pause_on_stop=True)
    assert sched.drive(sid) == "stopped"
    held = src.sent["job:0"]
    assert ex.outstanding == 1 and ex.task_of("job:0").task_id == held  # only the source's task is left
    with sqlite_store.transaction(write=True) as s:
        resume_study(s, sid)
    assert Scheduler(sqlite_store, ex, sources=[src]).drive(sid) == "completed"
    assert "job:0" not in src.accepted and ex.outstanding == 1
    ex.release(held)
    idle = Scheduler(sqlite_store, ex, sources=[src], poll_interval_s=0.05)
    idle.run(max_runtime_s=0.01)  # no runnable study: the idle loop polls for the sources
    assert src.accepted["job:0"].result is not None and src.accepted["job:0"].task_id == held


def test_source_prefixes_may_not_overlap(sqlite_store: Store) -> None:
    class Named(ListSource):
        def __init__(self, prefix: str) -> None:
            super().__init__(0)
            self.prefix = prefix

    ex = InProcessExecutor()
    with pytest.raises(ValueError, match="trial:"):
        Scheduler(sqlite_store, ex, sources=[Named("trial:x")])
    with pytest.raises(ValueError, match="job:"):
        Scheduler(sqlite_store, ex, sources=[Named("job:"), Named("job:a")])
    with pytest.raises(ValueError, match="non-empty"):
        Scheduler(sqlite_store, ex, sources=[Named("")])
