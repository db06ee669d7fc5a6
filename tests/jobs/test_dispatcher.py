"""The flight dispatcher's rules, over the in-process executor (real payloads, scripted delivery).

Each flight is the real simulator's: the in-process executor runs ``worker.evaluate.run_payload``
when it delivers. Only the transport is scripted (an error, a lost or held task, a duplicate),
and the deadline clock is the test's, so nothing waits. The rules: a flight is dispatched until it
has a result or ``max_attempts`` dispatches, a lost dispatch is sent again after its deadline, a
stopped scheduler's claim is taken over, a late, duplicate or superseded outcome changes nothing
(finished is final), and two schedulers never claim one flight.
"""

from __future__ import annotations

import datetime as dt
import threading

import numpy as np
import pytest
from sqlalchemy import select

from hushtune.names import EvaluationStatus
from services.executors.inprocess import DUPLICATE, HOLD, LOSE, Fail, InProcessExecutor
from services.jobs import FlightDispatcher, queries, records
from services.store import Store
from services.store.models import ControllerEvaluation, Flight
from services.studies.spec import WaypointSpec
from services.studies.testing import HOVER
from tests.jobs.conftest import add_controller

DEADLINE_S = 60.0


class Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _dispatcher(store: Store, clock: Clock, name: str = "a", **kw: object) -> FlightDispatcher:
    return FlightDispatcher(
        store, name=name, deadline_s=DEADLINE_S, max_attempts=3, heartbeat_ttl_s=30.0,
        sweep_every_s=0.0, look_every_s=0.0, clock=clock, **kw,  # type: ignore[arg-type]
    )  # fmt: skip


def _queue(store: Store, seeds: list[int]) -> tuple[int, list[int]]:
    """An evaluation of the manual gains on a hover, with ``seeds``; its id and its flights' ids."""
    cid = add_controller(store)
    with store.transaction(write=True) as s:
        view = queries.create_evaluation(s, cid, mission=[WaypointSpec(**w) for w in HOVER], seeds=seeds)
        ids = list(
            s.scalars(select(Flight.id).where(Flight.evaluation_id == view.id).order_by(Flight.number))
        )
    return view.id, ids


def _pump(d: FlightDispatcher, ex: InProcessExecutor, rounds: int = 1) -> None:
    """What the scheduler does for its sources: dispatch, poll, hand over the outcomes."""
    for _ in range(rounds):
        d.dispatch(ex)
        d.accept([o for o in ex.poll(0.0) if o.key.startswith(d.prefix)])


def _flights(store: Store, evaluation_id: int) -> list[tuple]:
    with store.transaction() as s:
        return [
            tuple(r)
            for r in s.execute(
                select(Flight.status, Flight.attempts, Flight.error, Flight.completed_at)
                .where(Flight.evaluation_id == evaluation_id)
                .order_by(Flight.number)
            )
        ]


def _evaluation(store: Store, evaluation_id: int) -> ControllerEvaluation:
    with store.transaction() as s:
        row = s.get(ControllerEvaluation, evaluation_id)
        assert row is not None
        return row


def test_each_seed_is_flown_once_and_the_mean_written(store: Store) -> None:
    from sim.engine import evaluate
    from sim.params import Scenario

    eid, ids = _queue(store, [3, 8])
    ex, clock = InProcessExecutor(parallelism=4), Clock()
    d = _dispatcher(store, clock)
    d.dispatch(ex)
    assert _evaluation(store, eid).status == EvaluationStatus.RUNNING
    assert [(t.product, t.keys) for t in ex.sent] == [
        ("flight", [f"job:{ids[0]}"]),
        ("flight", [f"job:{ids[1]}"]),
    ]
    d.accept(ex.poll(0.0))
    _pump(d, ex, 3)  # nothing more to do
    assert len(ex.sent) == 2 and d.dispatched == 2 and d.in_flight == 0
    assert [f[:3] for f in _flights(store, eid)] == [("complete", 1, None)] * 2
    row = _evaluation(store, eid)
    gains = np.asarray([ex.sent[0].items[0][1]] * 2)
    direct = evaluate(gains, Scenario.from_dict(row.scenario), np.asarray([3, 8]))
    assert row.status == EvaluationStatus.COMPLETE and row.error is None
    assert row.cost == (direct[0].cost + direct[1].cost) / 2  # bit for bit
    assert row.mean_spl_receivers_db is not None and row.completed_at is not None


def test_an_error_is_retried_then_the_flight_and_evaluation_fail_with_the_reason(store: Store) -> None:
    eid, ids = _queue(store, [1, 2])
    ex, clock = InProcessExecutor(parallelism=2), Clock()
    ex.script(f"job:{ids[0]}", Fail("boom"), Fail("boom"), Fail("boom"))
    ex.script(f"job:{ids[1]}", Fail("once"))
    d = _dispatcher(store, clock)
    _pump(d, ex, 5)
    flights = _flights(store, eid)
    assert flights[0][:3] == ("failed", 3, "failed 3 times; last: boom")
    assert flights[1][:3] == ("complete", 2, None)  # one error, then a result
    row = _evaluation(store, eid)
    assert row.status == EvaluationStatus.FAILED and row.error == "seed 1: failed 3 times; last: boom"
    assert row.cost is None
    assert len(ex.sent) == 5  # 3 + 2 dispatches, and none after the end


def test_a_lost_dispatch_is_sent_again_after_its_deadline(store: Store) -> None:
    eid, ids = _queue(store, [4])
    ex, clock = InProcessExecutor(), Clock()
    ex.script(f"job:{ids[0]}", LOSE)
    d = _dispatcher(store, clock)
    _pump(d, ex, 3)
    assert _flights(store, eid)[0][:2] == ("running", 1) and len(ex.sent) == 1  # before the deadline: wait
    clock.now += DEADLINE_S + 1
    _pump(d, ex, 2)
    assert _flights(store, eid)[0][:2] == ("complete", 2) and len(ex.sent) == 2
    assert ex.outstanding == 0  # the lost task was forgotten, not left to pile up


def test_lost_every_time_ends_failed_after_the_bound(store: Store) -> None:
    eid, ids = _queue(store, [4])
    ex, clock = InProcessExecutor(), Clock()
    ex.script(f"job:{ids[0]}", LOSE, LOSE, LOSE)
    d = _dispatcher(store, clock)
    for _ in range(4):
        _pump(d, ex)
        clock.now += DEADLINE_S + 1
    assert _flights(store, eid)[0][:3] == (
        "failed", 3, f"failed 3 times; last: no result within the deadline of {DEADLINE_S:g} s",
    )  # fmt: skip
    assert _evaluation(store, eid).status == EvaluationStatus.FAILED and len(ex.sent) == 3


def test_late_duplicate_and_superseded_outcomes_change_nothing(store: Store) -> None:
    eid, ids = _queue(store, [6])
    key = f"job:{ids[0]}"
    ex, clock = InProcessExecutor(), Clock()
    ex.script(key, HOLD, DUPLICATE)
    d = _dispatcher(store, clock)
    _pump(d, ex)
    held = ex.task_of(key).task_id
    clock.now += DEADLINE_S + 1
    _pump(d, ex, 3)  # re-sent; that one is delivered twice
    done = _flights(store, eid)
    assert done[0][:2] == ("complete", 2)
    ev = _evaluation(store, eid)
    ex.adopt({held: [key]})  # the held first dispatch reports late, as a superseded error ...
    ex.release(held, error="worker lost")
    _pump(d, ex)
    assert _flights(store, eid) == done and _evaluation(store, eid).completed_at == ev.completed_at
    assert len(ex.sent) == 2  # ... and nothing is sent again


def test_a_superseded_dispatch_that_delivers_first_completes_the_flight(store: Store) -> None:
    eid, ids = _queue(store, [6])
    key = f"job:{ids[0]}"
    ex, clock = InProcessExecutor(), Clock()
    ex.script(key, HOLD, HOLD)
    d = _dispatcher(store, clock)
    _pump(d, ex)
    first = ex.task_of(key).task_id
    clock.now += DEADLINE_S + 1
    _pump(d, ex)
    second = ex.task_of(key).task_id
    assert second != first and _flights(store, eid)[0][:2] == ("running", 2)
    ex.adopt({first: [key]})
    ex.release(first)  # the first dispatch's result arrives after all: the same flight
    _pump(d, ex)
    done = _flights(store, eid)
    assert done[0][0] == "complete" and _evaluation(store, eid).status == EvaluationStatus.COMPLETE
    ex.release(second, error="too late to matter")
    _pump(d, ex)
    assert _flights(store, eid) == done and len(ex.sent) == 2


def test_the_claims_of_a_stopped_scheduler_are_taken_over(store: Store) -> None:
    eid, ids = _queue(store, [9])
    key = f"job:{ids[0]}"
    stopped_ex, clock = InProcessExecutor(), Clock()
    stopped_ex.script(key, HOLD)
    stopped = _dispatcher(store, clock, name="stopped")
    _pump(stopped, stopped_ex)  # claimed and sent, then the scheduler goes silent
    ex = InProcessExecutor()
    other = _dispatcher(store, clock, name="other")
    _pump(other, ex, 2)
    assert _flights(store, eid)[0][:2] == ("running", 1) and not ex.sent  # its heartbeat is fresh
    with store.transaction(write=True) as s:  # 31 s of silence (the ttl is 30 s)
        flight = s.get(Flight, ids[0])
        assert flight is not None and flight.heartbeat_at is not None
        flight.heartbeat_at -= dt.timedelta(seconds=31)
    _pump(other, ex, 2)
    assert _flights(store, eid)[0][:2] == ("complete", 2) and len(ex.sent) == 1
    stopped_ex.release(stopped_ex.task_of(key).task_id)
    before = _flights(store, eid)
    _pump(stopped, stopped_ex)  # it comes back: its result is the same flight, already stored
    assert _flights(store, eid) == before


def test_a_submit_that_raises_ends_the_dispatch(store: Store) -> None:
    eid, _ = _queue(store, [2])

    class Refusing(InProcessExecutor):
        def submit(self, *args: object, **kwargs: object) -> dict[str, str]:
            raise ConnectionError("broker down")

    d = _dispatcher(store, Clock())
    _pump(d, Refusing())  # type: ignore[arg-type]
    assert _flights(store, eid)[0][:3] == ("queued", 1, "could not submit: ConnectionError: broker down")
    _pump(d, InProcessExecutor(), 2)
    assert _flights(store, eid)[0][:2] == ("complete", 2)


def test_outcomes_of_other_sources_are_ignored(store: Store) -> None:
    from services.executors.base import Outcome

    eid, _ = _queue(store, [2])
    d = _dispatcher(store, Clock())
    d.accept([Outcome("trial:1", "t", error="x"), Outcome("job:oops", "t", error="x")])
    assert _flights(store, eid)[0][:2] == ("queued", 0)


def test_two_schedulers_never_claim_the_same_flight(store: Store) -> None:
    n = 12
    cid = add_controller(store)
    with store.transaction(write=True) as s:
        for k in range(n // 4):
            queries.create_evaluation(
                s, cid, mission=[WaypointSpec(**w) for w in HOVER], seeds=[4 * k + j for j in range(4)]
            )
    barrier = threading.Barrier(2)
    won: dict[str, list[int]] = {"a": [], "b": []}

    def claimer(name: str) -> None:
        barrier.wait()
        while True:
            with store.transaction() as s:
                ids = records.queued(s, 2)
            with store.transaction(write=True) as s:
                got = records.claim(s, name, ids, DEADLINE_S)
            if not got and ids:
                continue  # the other one was faster: look again
            if not got:
                return
            won[name] += [c.flight_id for c in got]

    threads = [threading.Thread(target=claimer, args=(name,)) for name in won]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not set(won["a"]) & set(won["b"])
    assert len(won["a"]) + len(won["b"]) == n
    with store.transaction() as s:
        owners = dict(s.execute(select(Flight.id, Flight.claimed_by)).all())
    assert all(owners[i] == name for name, ids in won.items() for i in ids)


@pytest.mark.parametrize("max_attempts", [0, -1])
def test_bad_settings_name_the_field(store: Store, max_attempts: int) -> None:
    with pytest.raises(ValueError, match="max_attempts"):
        FlightDispatcher(store, max_attempts=max_attempts)
