"""The flights' work source: the scheduler calls it to dispatch flights and hands it their outcomes.

`FlightDispatcher` follows the scheduler's ``WorkSource`` protocol (``prefix``, ``dispatch``,
``accept``). The scheduler calls ``dispatch(executor)`` at least every ~0.25 s, idle or driving
a study; the dispatcher then

1. ends its own dispatches that are past their deadline (forgetting their tasks), renews the
   heartbeat of the others, and ends the dispatches of schedulers that stopped beating or
   whose deadline passed (every ``sweep_every_s``);
2. claims queued flights (compare-and-set, ``records.claim``) up to ``max_in_flight`` of its
   own outstanding, and submits each as a ``flight`` product with the key ``job:<flight id>``;
   after a look that found nothing it waits ``look_every_s`` before the next (each look is a
   database round trip: 3-9 ms on this shared machine, ``benchmarks/jobs.py``).

``hand_back(executor)`` (a graceful stop) forgets this dispatcher's tasks and puts their flights
back in the queue at once, without counting the dispatch; a scheduler that crashed instead is
recognized by its successor's first sweep (``records.abandoned``: a gone claimant of this host,
or a silent one after ``heartbeat_ttl_s``).

``accept(outcomes)`` stores results (a result is final, whichever dispatch delivered it) and
ends a dispatch whose current task reported an error; a dispatch that ends without a result goes
back to the queue until ``max_attempts`` dispatches, then fails with the reason. When the last
flight of an evaluation is final, the evaluation is written (``records.finish_evaluation``).

Nothing here blocks on the work: ``dispatch`` and ``accept`` are a few short transactions.
Database outages are logged and retried on the next call (a result lost with one comes back
through the deadline); the scheduler never sees them.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from sqlalchemy.orm import Session

from hushtune.names import EvaluationStatus
from services.executors.base import FLIGHT, Executor, Outcome
from services.jobs import records
from services.liveness import process_name
from services.store.db import Store, StoreError
from services.store.models import Flight

log = logging.getLogger(__name__)


@dataclass
class _Sent:
    """A dispatch of this scheduler that has not reported yet."""

    evaluation_id: int
    attempts: int
    task_id: str
    deadline: float
    """The dispatcher's ``clock()`` after which the dispatch is given up."""


class FlightDispatcher:
    """Dispatch queued flights to the scheduler's executor and store their results.

    Args:
        store: the database.
        name: the claimant recorded on flights (default ``host:pid:random``); give each
            scheduler process its own.
        deadline_s: a flight not back within this time is dispatched again.
        max_attempts: dispatches of a flight before it fails.
        heartbeat_ttl_s: another scheduler's claim that was not renewed for this long is
            taken to belong to a stopped scheduler, and its flight is dispatched again.
        max_in_flight: most flights of this dispatcher outstanding at once (default: the
            executor's parallelism), so flights share the workers with trials.
        sweep_every_s: how often deadlines and heartbeats are looked at.
        look_every_s: after a look found no queued flight, how long until the next one (the
            scheduler calls ``dispatch`` four times a second, and each look is a database
            round trip); a new evaluation waits at most this long to start.
        clock: the monotonic clock of the deadlines (tests pass their own, so a deadline can
            pass without waiting for it).
    """

    prefix = "job:"

    def __init__(
        self,
        store: Store,
        *,
        name: str | None = None,
        deadline_s: float = 600.0,
        max_attempts: int = 3,
        heartbeat_ttl_s: float = 30.0,
        max_in_flight: int | None = None,
        sweep_every_s: float | None = None,
        look_every_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if max_attempts < 1:
            raise ValueError(f"max_attempts: must be >= 1, got {max_attempts}")
        if deadline_s <= 0 or heartbeat_ttl_s <= 0:
            raise ValueError("deadline_s and heartbeat_ttl_s must be > 0")
        self.store = store
        self.name = name or process_name()
        self.deadline_s = deadline_s
        self.max_attempts = max_attempts
        self.heartbeat_ttl_s = heartbeat_ttl_s
        self.max_in_flight = max_in_flight
        self.sweep_every_s = sweep_every_s if sweep_every_s is not None else min(heartbeat_ttl_s / 3.0, 5.0)
        self.dispatched = 0
        """Flights submitted by this dispatcher (a counter for tests and logs)."""
        self.look_every_s = look_every_s
        self.clock = clock
        self._sent: dict[int, _Sent] = {}
        self._last_sweep = -1e18
        self._next_look = -1e18

    @property
    def in_flight(self) -> int:
        """Flights this dispatcher sent that have not reported yet."""
        return len(self._sent)

    # ------------------------------------------------------------------ WorkSource
    def dispatch(self, executor: Executor) -> None:
        """Sweep deadlines and heartbeats (now and then), then claim and submit queued flights."""
        try:
            now = self.clock()
            if now - self._last_sweep >= self.sweep_every_s:
                self._last_sweep = now
                self._sweep(executor, now)
            free = (self.max_in_flight or executor.parallelism) - len(self._sent)
            if free > 0 and now >= self._next_look and not self._claim_and_submit(executor, free):
                self._next_look = now + self.look_every_s  # nothing queued: look again later
        except StoreError as exc:
            log.warning("flights: database unavailable (%s); retrying", exc)

    def hand_back(self, executor: Executor) -> int:
        """Give every outstanding dispatch back to the queue (a graceful stop); return how many.

        The tasks are forgotten (a local pool's work dies with it; a fleet's result would come
        back to nobody), and the flights are queued again with their attempt uncounted, so the
        next scheduler flies them at once. A database outage leaves them to the successor's sweep.
        """
        if not self._sent:
            return 0
        executor.forget(sorted({sent.task_id for sent in self._sent.values()}))
        sent, self._sent = self._sent, {}
        try:
            with self.store.transaction(write=True) as s:
                n = sum(
                    records.hand_back(s, fid, claimed_by=self.name, attempts=x.attempts)
                    for fid, x in sorted(sent.items())
                )
        except StoreError as exc:
            log.warning("flights: could not hand back %d dispatches (%s)", len(sent), exc)
            return 0
        if n:
            log.info("flights: handed %d dispatches back to the queue", n)
        return n

    def accept(self, outcomes: Sequence[Outcome]) -> None:
        """Store the outcomes of flights (keys ``job:<id>``); others are ignored."""
        mine: list[tuple[int, Outcome]] = []
        for out in outcomes:
            flight_id = self._flight_id(out.key)
            if flight_id is not None:
                mine.append((flight_id, out))
        if not mine:
            return
        try:
            with self.store.transaction(write=True) as s:
                touched: set[int] = set()
                for flight_id, out in mine:
                    evaluation_id = self._accept_one(s, flight_id, out)
                    if evaluation_id is not None:
                        touched.add(evaluation_id)
                for evaluation_id in sorted(touched):
                    records.finish_evaluation(s, evaluation_id)
        except StoreError as exc:
            # The results are lost with the transaction; their deadlines dispatch them again.
            log.warning("flights: could not store %d outcomes (%s)", len(mine), exc)

    # ------------------------------------------------------------------ steps
    def _flight_id(self, key: str) -> int | None:
        if not key.startswith(self.prefix):
            return None
        try:
            return int(key[len(self.prefix) :])
        except ValueError:
            log.warning("flights: ignoring an outcome with the malformed key %r", key)
            return None

    def _accept_one(self, s: Session, flight_id: int, out: Outcome) -> int | None:
        """Store one outcome; return the flight's evaluation id if the flight became final."""
        sent = self._sent.get(flight_id)
        current = sent is not None and sent.task_id == out.task_id
        error = out.error
        if out.result is not None:
            try:
                parts = records.check_result(out.result)
            except ValueError as exc:
                error = str(exc)
            else:
                if current:
                    del self._sent[flight_id]
                if records.complete(s, flight_id, parts, out.task_id, out.worker):
                    return self._evaluation_of(s, flight_id)
                return None
        if not current or sent is None:
            return None  # an error of a superseded dispatch says nothing about the current one
        del self._sent[flight_id]
        ended = records.end_dispatch(
            s,
            flight_id,
            claimed_by=self.name,
            attempts=sent.attempts,
            reason=error or "unknown error",
            max_attempts=self.max_attempts,
        )
        return sent.evaluation_id if ended == EvaluationStatus.FAILED else None

    @staticmethod
    def _evaluation_of(s: Session, flight_id: int) -> int | None:
        flight = s.get(Flight, flight_id)
        return None if flight is None else int(flight.evaluation_id)

    def _sweep(self, executor: Executor, now: float) -> None:
        expired = {fid: sent for fid, sent in self._sent.items() if now > sent.deadline}
        if expired:
            executor.forget(sorted({sent.task_id for sent in expired.values()}))
        with self.store.transaction(write=True) as s:
            failed: set[int] = set()
            for flight_id, sent in expired.items():
                del self._sent[flight_id]
                reason = f"no result within the deadline of {self.deadline_s:g} s"
                ended = records.end_dispatch(
                    s, flight_id, claimed_by=self.name, attempts=sent.attempts,
                    reason=reason, max_attempts=self.max_attempts,
                )  # fmt: skip
                if ended == EvaluationStatus.FAILED:
                    failed.add(sent.evaluation_id)
            records.heartbeat(s, self.name, sorted(self._sent))
            for flight_id, claimant, attempts, reason in records.abandoned(
                s, self.name, self.heartbeat_ttl_s, list(self._sent)
            ):
                ended = records.end_dispatch(
                    s, flight_id, claimed_by=claimant, attempts=attempts,
                    reason=reason, max_attempts=self.max_attempts,
                )  # fmt: skip
                if ended == EvaluationStatus.FAILED:
                    evaluation_id = self._evaluation_of(s, flight_id)
                    if evaluation_id is not None:
                        failed.add(evaluation_id)
            for evaluation_id in sorted(failed):
                records.finish_evaluation(s, evaluation_id)

    def _claim_and_submit(self, executor: Executor, limit: int) -> bool:
        """Claim and submit up to ``limit`` queued flights; False if none was queued."""
        # Look first, in a read: the scheduler calls this four times a second, and on SQLite a
        # write transaction takes the database's one write lock even when there is nothing to do.
        with self.store.transaction() as s:
            ids = records.queued(s, limit)
        if not ids:
            return False
        with self.store.transaction(write=True) as s:
            claimed = records.claim(s, self.name, ids, self.deadline_s)
            work = records.work_of(s, sorted({c.evaluation_id for c in claimed})) if claimed else {}
        if not claimed:
            return True  # another scheduler took them: there may be more
        by_evaluation: dict[int, list[records.Claimed]] = {}
        for c in claimed:
            by_evaluation.setdefault(c.evaluation_id, []).append(c)
        tasks: dict[int, str] = {}
        failures: list[tuple[records.Claimed, str]] = []
        for evaluation_id, group in by_evaluation.items():
            if evaluation_id not in work:
                continue  # deleted since the claim: its flights went with it
            scenario, gains = work[evaluation_id]
            items = [(f"{self.prefix}{c.flight_id}", list(gains), c.seed) for c in group]
            try:
                assigned = executor.submit(scenario, items, product=FLIGHT)
            except Exception as exc:  # the executor could not take them: end the dispatch now
                log.warning("flights: could not submit evaluation %s (%s)", evaluation_id, exc)
                failures.extend((c, f"could not submit: {type(exc).__name__}: {exc}") for c in group)
                continue
            deadline = self.clock() + self.deadline_s
            for c in group:
                task_id = assigned[f"{self.prefix}{c.flight_id}"]
                self._sent[c.flight_id] = _Sent(c.evaluation_id, c.attempts, task_id, deadline)
                tasks[c.flight_id] = task_id
            self.dispatched += len(group)
        with self.store.transaction(write=True) as s:
            records.record_tasks(s, self.name, tasks)
            failed: set[int] = set()
            for c, reason in failures:
                ended = records.end_dispatch(
                    s, c.flight_id, claimed_by=self.name, attempts=c.attempts,
                    reason=reason, max_attempts=self.max_attempts,
                )  # fmt: skip
                if ended == EvaluationStatus.FAILED:
                    failed.add(c.evaluation_id)
            for evaluation_id in sorted(failed):
                records.finish_evaluation(s, evaluation_id)
        return True
