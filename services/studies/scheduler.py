"""The scheduler loop (architecture document, "The scheduler loop").

One `Scheduler` drives studies one at a time; several may run against one
database (PostgreSQL), and a study is never driven by two at once (see
``services.studies.lease``). Per study:

1. take the lease (compare-and-set with expiry; renewed by a heartbeat);
2. restore the optimizer from the last committed state;
3. re-dispatch trials that were asked but never told (same number and seed,
   so the same outcome);
4. ``ask``; write the new ``pending`` trials and the optimizer state in ONE
   transaction; dispatch them to the executor in chunks;
5. ingest outcomes as they arrive (idempotently, with the budget counters);
   an outcome that is an error, or a chunk past its deadline, is re-dispatched
   alone until ``max_attempts`` failures, then the trial is ``failed`` with the
   spec's penalty cost; when the generation is final, ``tell`` it in trial
   order and commit the state;
6. stop on the budget (evaluations, active seconds summed across restarts,
   target cost), pause or cancel; store the best controller at the end.

Determinism: generations are synchronous (ask, evaluate all, tell all in
number order), the candidates are a function of the seed and the told costs,
and seeds are a function of the study seed and the trial number, so a study
killed at any point and resumed produces exactly the trials of an
uninterrupted run (for the evaluation and target-cost budgets).
"""

from __future__ import annotations

import datetime as dt
import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import insert, select, update

from hushtune.names import N_GAINS
from services.executors.base import Executor, Outcome
from services.executors.source import DISPATCH_EVERY_S, WorkSource
from services.store.db import Store, StoreError, StoreUnavailable
from services.store.models import FINAL_TRIAL_STATUSES, Study, Trial, utcnow
from services.studies import lease as leases
from services.studies.records import complete_trial, fail_trial, store_best_controller
from services.studies.spec import StudySpec, parse_spec

log = logging.getLogger(__name__)

TRIAL_PREFIX = "trial:"
"""Executor keys of trials: ``trial:<trial id>``."""
BASELINE_PREFIX = "baseline:"
"""Executor key of a study's baseline: ``baseline:<study id>``."""


def trial_key(trial_id: int) -> str:
    """The executor key of trial ``trial_id``."""
    return f"{TRIAL_PREFIX}{trial_id}"


def trial_seed(study_seed: int, number: int, seeding: str) -> int:
    """The simulator seed of trial ``number``: the study seed (``common``) or a hash of both.

    ``per_trial`` seeds come from ``numpy.random.SeedSequence((study_seed, number))``,
    so they are the same in every process and on every machine.
    """
    if seeding == "common":
        return int(study_seed)
    return int(np.random.SeedSequence((int(study_seed), int(number))).generate_state(1)[0] & 0x7FFFFFFF)


def _check_prefixes(prefixes: list[str]) -> None:
    """Refuse source prefixes that are empty, or that one key could match twice.

    Raises:
        ValueError: naming the offending prefix.
    """
    taken = [TRIAL_PREFIX, BASELINE_PREFIX]
    for p in prefixes:
        if not p:
            raise ValueError("sources: a work source needs a non-empty key prefix")
        clash = [q for q in taken if p.startswith(q) or q.startswith(p)]
        if clash:
            raise ValueError(f"sources: prefix {p!r} overlaps {clash[0]!r}")
        taken.append(p)


@dataclass(frozen=True)
class Progress:
    """A snapshot for progress displays, emitted after each ingest."""

    study_id: int
    n_done: int
    n_failed: int
    max_evaluations: int | None
    best_cost: float | None
    active_seconds: float
    max_active_seconds: float | None
    evals_per_s: float


@dataclass
class _Slot:
    """An outstanding trial in memory: what to send and where it is."""

    trial_id: int
    number: int
    gains: list[float]
    seed: int
    failures: int
    task_id: str | None = None
    deadline: float = 0.0
    last_error: str | None = None
    final: bool = False
    retry_alone: bool = False
    sent_as: str | None = None
    """On resume: the task an earlier scheduler sent this trial in (``trials.task_id``)."""
    sent_until: dt.datetime | None = None
    """On resume: that dispatch's deadline (``trials.deadline_at``)."""

    @property
    def key(self) -> str:
        """The executor key of this trial."""
        return trial_key(self.trial_id)


@dataclass
class _Ctx:
    """A study being driven."""

    study_id: int
    spec: StudySpec
    scenario: dict[str, Any]
    optimizer: Any
    mark: float = field(default_factory=time.monotonic)
    session_done: int = 0
    session_started: float = field(default_factory=time.monotonic)


class Scheduler:
    """Drives runnable studies: lease, ask, dispatch, ingest, tell, until the budget ends.

    Args:
        store: the database.
        executor: where batches run.
        name: unique scheduler name (default ``host:pid:random``), recorded on trials.
        lease_ttl_s: lease lifetime; renewed every third of it while driving.
        batch_deadline_s: a chunk not back within this time is re-dispatched.
        max_attempts: failed dispatches (errors or deadlines) before a trial is ``failed``.
        poll_interval_s: sleep between looks for runnable studies when idle.
        chunk_size: candidates per executor task (default: the executor's).
        on_progress: called with a `Progress` after each ingest.
        pause_on_stop: when ``stop`` is requested, pause the study (embedded
            ``hushtune tune``) instead of only releasing the lease for another scheduler.
        sources: other work sharing the executor (``services.executors.source``); each is
            dispatched at least every ``DISPATCH_EVERY_S`` while the scheduler runs and gets
            the outcomes whose key starts with its prefix.

    Raises:
        ValueError: a bad setting, or a source prefix that is empty or overlaps another.
    """

    def __init__(
        self,
        store: Store,
        executor: Executor,
        *,
        name: str | None = None,
        lease_ttl_s: float = 30.0,
        batch_deadline_s: float = 600.0,
        max_attempts: int = 3,
        poll_interval_s: float = 2.0,
        chunk_size: int | None = None,
        on_progress: Callable[[Progress], None] | None = None,
        pause_on_stop: bool = False,
        sources: Sequence[WorkSource] = (),
    ) -> None:
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {max_attempts}")
        if lease_ttl_s <= 0 or batch_deadline_s <= 0:
            raise ValueError("lease_ttl_s and batch_deadline_s must be > 0")
        self.store = store
        self.executor = executor
        self.name = name or f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        self.lease_ttl_s = lease_ttl_s
        self.batch_deadline_s = batch_deadline_s
        self.max_attempts = max_attempts
        self.poll_interval_s = poll_interval_s
        self.chunk_size = chunk_size
        self.on_progress = on_progress
        self.pause_on_stop = pause_on_stop
        self.stop_event = threading.Event()
        self._heartbeat_every = max(min(lease_ttl_s / 3.0, 1.0), 0.05)
        self.sources = tuple(sources)
        _check_prefixes([src.prefix for src in self.sources])
        self._tasks: set[str] = set()
        """Task ids this scheduler submitted or adopted for its studies (and may forget)."""
        self._next_dispatch = 0.0

    # ------------------------------------------------------------------ outer loop
    def run(
        self,
        *,
        study_ids: list[int] | None = None,
        until_idle: bool = False,
        max_runtime_s: float | None = None,
    ) -> None:
        """Drive runnable studies until stopped (or, with ``until_idle``, none is left).

        Args:
            study_ids: only these studies.
            until_idle: return as soon as no runnable study is waiting.
            max_runtime_s: return after this long (between studies).
        """
        t0 = time.monotonic()
        while not self.stop_event.is_set():
            if max_runtime_s is not None and time.monotonic() - t0 > max_runtime_s:
                return
            try:
                with self.store.transaction() as s:
                    candidates = leases.runnable_study_ids(s, only=study_ids)
                    # Leased by another (maybe dead) scheduler: not idle until the lease is resolved.
                    waiting = bool(candidates) or leases.has_runnable(s, only=study_ids)
            except StoreUnavailable as exc:
                log.warning("database unavailable (%s); retrying", exc)
                self._idle(min(self.poll_interval_s, 1.0))
                continue
            driven = False
            for sid in candidates:
                if self.stop_event.is_set():
                    break
                try:
                    outcome = self.drive(sid)
                except StoreError:
                    # A database error that is not a lost connection: keep the scheduler alive;
                    # the study is retried from its committed state once its lease expires.
                    log.exception("study %s: database error; will retry", sid)
                    self._forget_own()
                    self._idle(self.poll_interval_s)
                    break
                if outcome != "not_acquired":
                    driven = True
                    break
            if not driven:
                if until_idle and not waiting:
                    return
                self._idle(self.poll_interval_s)

    def stop(self) -> None:
        """Ask the loop to stop at the next check (safe from a signal handler)."""
        self.stop_event.set()

    # ------------------------------------------------------------------ the shared executor
    def _pump(self, timeout: float) -> list[Outcome]:
        """Dispatch the sources when due, poll the executor, route outcomes; return the scheduler's.

        Waits at most ``timeout`` seconds (also when nothing is outstanding, so the callers'
        loops never spin).
        """
        if self.sources and time.monotonic() >= self._next_dispatch:
            for src in self.sources:
                src.dispatch(self.executor)
            self._next_dispatch = time.monotonic() + DISPATCH_EVERY_S
        if self.executor.outstanding:
            outcomes = self.executor.poll(timeout=timeout)
        else:
            self.stop_event.wait(timeout)
            outcomes = []
        return self._route(outcomes) if outcomes else outcomes

    def _route(self, outcomes: list[Outcome]) -> list[Outcome]:
        """Hand each source its outcomes (by key prefix); return the scheduler's own."""
        own: list[Outcome] = []
        theirs: dict[int, list[Outcome]] = {}
        for out in outcomes:
            if out.key.startswith((TRIAL_PREFIX, BASELINE_PREFIX)):
                own.append(out)
                self._tasks.discard(out.task_id)
                continue
            for i, src in enumerate(self.sources):
                if out.key.startswith(src.prefix):
                    theirs.setdefault(i, []).append(out)
                    break
            else:
                log.warning("outcome for unknown key %r dropped", out.key)
        for i, batch in theirs.items():
            self.sources[i].accept(batch)
        return own

    def _idle(self, seconds: float) -> bool:
        """Serve the sources for ``seconds`` (instead of sleeping); True if a stop was requested."""
        end = time.monotonic() + seconds
        while not self.stop_event.is_set():
            left = end - time.monotonic()
            if left <= 0:
                return False
            self._pump(min(left, DISPATCH_EVERY_S))  # a study's stale outcomes: its tasks are forgotten
        return True

    def _forget_own(self) -> None:
        """Forget the tasks of this scheduler's studies, and only those (sources keep theirs)."""
        if self._tasks:
            self.executor.forget(sorted(self._tasks))
            self._tasks.clear()

    # ------------------------------------------------------------------ one study
    def drive(self, study_id: int) -> str:
        """Drive one study until it stops; return why.

        Returns:
            ``not_acquired``, ``completed``, ``paused``, ``cancelled``, ``failed``,
            ``stopped`` (stop requested) or ``lost_lease``.
        """
        backoff = 0.5
        while True:
            try:
                return self._drive(study_id)
            except StoreUnavailable as exc:
                # The database went away (restart, failover). Forget in-flight work and
                # start over from the committed state once it is back: the same path as a
                # scheduler restart, so nothing is lost or doubled.
                log.warning("study %s: database unavailable (%s); recovering", study_id, exc)
                self._forget_own()
                if self._idle(backoff):
                    return "stopped"
                backoff = min(backoff * 2, 5.0)
            except leases.LeaseLost:
                self._forget_own()
                return "lost_lease"

    def _drive(self, study_id: int) -> str:
        with self.store.transaction(write=True) as s:
            if not leases.acquire(s, study_id, self.name, self.lease_ttl_s):
                return "not_acquired"
            study = s.get(Study, study_id)
            assert study is not None
            if study.started_at is None:
                study.started_at = utcnow()
            try:
                ctx = self._context(study)
            except (ValueError, TypeError, KeyError) as exc:
                study.status = "failed"
                study.error = f"cannot start: {exc}"
                study.finished_at = utcnow()
                leases.release(s, study_id, self.name)
                return "failed"
        self._forget_own()
        while True:
            try:
                outcome = self._step(ctx)
            except (StoreError, leases.LeaseLost):
                raise
            except Exception as exc:  # an optimizer or spec defect: fail this study, keep the scheduler
                log.exception("study %s failed", study_id)
                self._fail_study(ctx, f"{type(exc).__name__}: {exc}")
                return "failed"
            if outcome is not None:
                return outcome

    def _fail_study(self, ctx: _Ctx, error: str) -> None:
        self._forget_own()
        with self.store.transaction(write=True) as s:
            study = self._fence(s, ctx)
            study.error = error[:4000]
            self._finish(s, study, "failed", "error")

    def _context(self, study: Study) -> _Ctx:
        from services.optimizers import make_optimizer, restore

        spec = parse_spec(study.spec)
        opt_spec = spec.optimizer_spec()
        if study.optimizer_state is not None:
            optimizer = restore(opt_spec, study.optimizer_state)
        else:
            optimizer = make_optimizer(
                opt_spec,
                dim=N_GAINS,
                bounds=spec.bounds(),
                seed=int(study.seed),
                warm_start=study.warm_start_gains,
            )
        return _Ctx(study_id=study.id, spec=spec, scenario=study.scenario, optimizer=optimizer)

    def _fence(self, s: Any, ctx: _Ctx) -> Study:
        now = time.monotonic()
        study = leases.fence(s, ctx.study_id, self.name, self.lease_ttl_s, now - ctx.mark)
        ctx.mark = now
        return study

    def _step(self, ctx: _Ctx) -> str | None:
        """One generation. Returns a stop reason, or None to go on.

        The tell of the previous generation, the budget check, the ask of the next
        generation and its trials (written ``running``, attempt 1) share ONE fenced
        transaction, so the committed optimizer state always matches the trials.
        """
        with self.store.transaction(write=True) as s:
            study = self._fence(s, ctx)
            stop = self._control(s, study, ctx)
            if stop is not None:
                return stop
            rows = self._outstanding_rows(s, study)
            if rows and all(t.status in FINAL_TRIAL_STATUSES for t in rows):
                self._tell(s, study, ctx, rows)
                rows = []
            fresh = not rows
            if fresh:
                reason = self._budget_reason(study)
                n = self._ask_size(study, ctx)
                if reason is None and n == 0:
                    reason = "max_evaluations"
                if reason is not None:
                    self._finish(s, study, "completed", reason)
                    return "completed"
                slots = self._ask(s, study, ctx, n)
            else:
                slots = [self._slot(t) for t in rows]
        if fresh:
            self._submit(ctx, slots)
        else:  # resumed mid-generation: keep what is final, adopt what still runs, re-send the rest
            waiting = [sl for sl in slots if not sl.final]
            adopted = self._adopt(ctx, waiting)
            self._dispatch(ctx, [sl for sl in waiting if sl.trial_id not in adopted])
        return self._evaluate(ctx, slots)

    def _adopt(self, ctx: _Ctx, slots: list[_Slot]) -> set[int]:
        """Hand the executor the tasks an earlier scheduler sent and that have time left.

        A scheduler that died (or lost its database) leaves its last generation queued or
        running on the workers; collecting those results instead of sending the trials again
        saves up to a generation of work per restart and keeps the fleet free of duplicates.
        Returns the trial ids adopted; their deadlines are the stored ones.
        """
        if not self.executor.adopts:
            return set()
        now = utcnow()
        tasks: dict[str, list[_Slot]] = {}
        for sl in slots:
            if sl.sent_as and sl.sent_until is not None and sl.sent_until > now:
                tasks.setdefault(sl.sent_as, []).append(sl)
        found = self.executor.adopt({t: [sl.key for sl in group] for t, group in tasks.items()})
        self._tasks.update(found)
        adopted: set[int] = set()
        for task_id in found:
            for sl in tasks[task_id]:
                sl.task_id = task_id
                sl.deadline = time.monotonic() + (sl.sent_until - now).total_seconds()  # type: ignore[operator]
                adopted.add(sl.trial_id)
        if adopted:
            log.info("study %s: adopted %d trials in %d tasks of an earlier scheduler",
                     ctx.study_id, len(adopted), len(found))
        return adopted

    def _control(self, s: Any, study: Study, ctx: _Ctx) -> str | None:
        """React to pause, cancel or a stop request (inside a fenced transaction)."""
        if study.status == "queued":
            study.status = "running"  # resumed while we held the lease
        if study.status == "paused":
            leases.release(s, study.id, self.name)
            return "paused"
        if study.status == "cancelled":
            self._cancel_outstanding(s, study)
            store_best_controller(s, study)
            leases.release(s, study.id, self.name)
            return "cancelled"
        if study.status != "running":
            leases.release(s, study.id, self.name)
            return study.status
        if self.stop_event.is_set():
            if self.pause_on_stop:
                study.status = "paused"
            leases.release(s, study.id, self.name)
            return "stopped"
        return None

    @staticmethod
    def _cancel_outstanding(s: Any, study: Study) -> None:
        rows = s.scalars(
            select(Trial).where(Trial.study_id == study.id, Trial.status.not_in(FINAL_TRIAL_STATUSES))
        )
        for trial in rows:
            fail_trial(s, study, trial, "study cancelled", parse_spec(study.spec).failure_penalty)

    def _finish(self, s: Any, study: Study, status: str, reason: str) -> None:
        study.status = status
        study.stop_reason = reason
        study.finished_at = utcnow()
        store_best_controller(s, study)
        leases.release(s, study.id, self.name)

    @staticmethod
    def _budget_reason(study: Study) -> str | None:
        if study.max_evaluations is not None and study.n_done >= study.max_evaluations:
            return "max_evaluations"
        if study.max_active_seconds is not None and study.active_seconds >= study.max_active_seconds:
            return "max_active_seconds"
        if (
            study.target_cost is not None
            and study.best_cost is not None
            and study.best_cost <= study.target_cost
        ):
            return "target_cost"
        return None

    @staticmethod
    def _ask_size(study: Study, ctx: _Ctx) -> int:
        n = ctx.spec.effective_batch_size
        if study.max_evaluations is not None:
            n = min(n, study.max_evaluations - study.next_number)
        return max(n, 0)

    @staticmethod
    def _outstanding_rows(s: Any, study: Study) -> list[Trial]:
        """Trials asked but not yet told (the current generation), in number order."""
        return list(
            s.scalars(
                select(Trial)
                .where(Trial.study_id == study.id, Trial.generation > study.told_generation)
                .order_by(Trial.number)
            )
        )

    @staticmethod
    def _slot(t: Trial) -> _Slot:
        return _Slot(
            trial_id=t.id,
            number=t.number,
            gains=list(t.gains),
            seed=int(t.seed),
            failures=t.failures,
            final=t.status in FINAL_TRIAL_STATUSES,
            last_error=t.error,
            retry_alone=t.failures > 0,
            sent_as=t.task_id if t.status == "running" else None,
            sent_until=t.deadline_at if t.status == "running" else None,
        )

    def _ask(self, s: Any, study: Study, ctx: _Ctx, n: int) -> list[_Slot]:
        """Ask ``n`` candidates and write them with the optimizer state (same transaction).

        One multi-row INSERT ... RETURNING, not ``n`` ORM objects: the ask sits on the
        critical path between two generations, when every worker is idle (the whole ask of
        64 trials on PostgreSQL took 47 ms with ORM objects, 16-20 ms this way).
        """
        X = np.asarray(ctx.optimizer.ask(n), dtype=np.float64)
        if X.shape != (n, N_GAINS) or not np.isfinite(X).all():
            raise ValueError(f"optimizer returned candidates of shape {X.shape} (expected ({n}, {N_GAINS}))")
        generation = study.generation + 1
        seeding = ctx.spec.turbulence.seeding
        now = utcnow()
        deadline_at = now + dt.timedelta(seconds=self.batch_deadline_s)
        rows = [
            {
                "study_id": study.id,
                "number": study.next_number + i,
                "generation": generation,
                "gains": [float(g) for g in row],
                "seed": trial_seed(int(study.seed), study.next_number + i, seeding),
                "status": "running",
                "attempts": 1,
                "failures": 0,
                "scheduler": self.name,
                "created_at": now,
                "dispatched_at": now,
                "deadline_at": deadline_at,
            }
            for i, row in enumerate(X)
        ]
        stmt = insert(Trial).returning(Trial.id, sort_by_parameter_order=True)
        ids = s.execute(stmt, rows).scalars().all()
        study.next_number += n
        study.generation = generation
        study.optimizer_state = ctx.optimizer.state()
        s.flush()
        return [
            _Slot(int(i), r["number"], r["gains"], int(r["seed"]), 0) for i, r in zip(ids, rows, strict=True)
        ]

    # ------------------------------------------------------------------ evaluation
    def _dispatch(self, ctx: _Ctx, slots: list[_Slot]) -> None:
        """Re-dispatch: mark ``slots`` running (attempts + 1, new deadline), then submit them."""
        if not slots:
            return
        now = utcnow()
        deadline_at = now + dt.timedelta(seconds=self.batch_deadline_s)
        with self.store.transaction(write=True) as s:
            self._fence(s, ctx)
            rows = {
                t.id: t for t in s.scalars(select(Trial).where(Trial.id.in_([sl.trial_id for sl in slots])))
            }
            for slot in slots:
                trial = rows[slot.trial_id]
                if trial.status in FINAL_TRIAL_STATUSES:
                    slot.final = True
                    continue
                trial.status = "running"
                trial.attempts += 1
                trial.dispatched_at = now
                trial.deadline_at = deadline_at
                trial.scheduler = self.name
        self._submit(ctx, [sl for sl in slots if not sl.final])

    def _submit(self, ctx: _Ctx, slots: list[_Slot]) -> None:
        """Hand slots to the executor: together in chunks, or alone when retried after a failure."""
        together = [sl for sl in slots if not sl.retry_alone]
        alone = [sl for sl in slots if sl.retry_alone]
        assigned: dict[str, str] = {}
        if together:
            items = [(sl.key, sl.gains, sl.seed) for sl in together]
            assigned.update(self.executor.submit(ctx.scenario, items, self.chunk_size))
        for sl in alone:
            assigned.update(self.executor.submit(ctx.scenario, [(sl.key, sl.gains, sl.seed)], 1))
        self._tasks.update(assigned.values())
        deadline = time.monotonic() + self.batch_deadline_s
        for sl in slots:
            sl.task_id = assigned[sl.key]
            sl.deadline = deadline
        self._record_tasks(ctx, slots)

    def _record_tasks(self, ctx: _Ctx, slots: list[_Slot]) -> None:
        """Store which task carries each trial, so that a successor can adopt the task.

        Written after sending (a crash before this line leaves no id, and the successor
        simply sends the trials again), one UPDATE per task, fenced; skipped for executors
        that cannot adopt (the local pool's work dies with its scheduler).
        """
        if not self.executor.adopts:
            return
        by_task: dict[str, list[int]] = {}
        for sl in slots:
            if sl.task_id is not None:
                by_task.setdefault(sl.task_id, []).append(sl.trial_id)
        if not by_task:
            return
        with self.store.transaction(write=True) as s:
            self._fence(s, ctx)
            for task_id, ids in by_task.items():
                s.execute(
                    update(Trial)
                    .where(Trial.id.in_(ids), Trial.status == "running")
                    .values(task_id=task_id)
                    .execution_options(synchronize_session=False)
                )

    def _evaluate(self, ctx: _Ctx, slots: list[_Slot]) -> str | None:
        """Wait until every slot of the generation is final; None, or a stop reason."""
        by_key = {sl.key: sl for sl in slots}
        last_beat = time.monotonic()
        while not all(sl.final for sl in slots):
            outcomes = self._pump(min(self._heartbeat_every, DISPATCH_EVERY_S))
            now = time.monotonic()
            expired = [sl for sl in slots if not sl.final and sl.task_id is not None and now > sl.deadline]
            if expired:
                gone = sorted({sl.task_id for sl in expired if sl.task_id})
                self.executor.forget(gone)
                self._tasks.difference_update(gone)
                for sl in expired:
                    sl.last_error = f"no result within the batch deadline of {self.batch_deadline_s:g} s"
                    sl.task_id = None
            relevant = [o for o in outcomes if o.key in by_key and not by_key[o.key].final]
            if not (relevant or expired or now - last_beat >= self._heartbeat_every):
                continue
            retry, status = self._ingest(ctx, by_key, relevant, expired)
            last_beat = time.monotonic()
            if (status in ("paused", "cancelled") or self.stop_event.is_set()) and not all(
                sl.final for sl in slots
            ):
                self._forget_own()
                stop = self._step_control(ctx)
                if stop is not None:
                    return stop
                # Resumed before we noticed: send the forgotten work again.
                retry = [sl for sl in slots if not sl.final]
            if retry:
                self._dispatch(ctx, retry)
        return None

    def _step_control(self, ctx: _Ctx) -> str | None:
        with self.store.transaction(write=True) as s:
            study = self._fence(s, ctx)
            return self._control(s, study, ctx)

    def _ingest(
        self, ctx: _Ctx, by_key: dict[str, _Slot], outcomes: list[Outcome], expired: list[_Slot]
    ) -> tuple[list[_Slot], str]:
        """Write outcomes and failures in one fenced transaction.

        Returns:
            The slots to re-dispatch, and the study's status (to notice pause/cancel).
        """
        retry: list[_Slot] = []
        with self.store.transaction(write=True) as s:
            study = self._fence(s, ctx)
            status = study.status
            penalty = ctx.spec.failure_penalty
            seen: set[int] = set()
            ids = {by_key[o.key].trial_id for o in outcomes} | {sl.trial_id for sl in expired}
            rows = {t.id: t for t in s.scalars(select(Trial).where(Trial.id.in_(ids)))} if ids else {}
            for out in outcomes:
                slot = by_key[out.key]
                if slot.trial_id in seen or slot.final:
                    continue
                if slot.task_id is not None and out.task_id != slot.task_id and out.error is not None:
                    continue  # an error from a superseded dispatch says nothing about the current one
                seen.add(slot.trial_id)
                trial = rows[slot.trial_id]
                trial.task_id = out.task_id  # the dispatch that delivered (or failed) it
                if out.result is not None:
                    complete_trial(s, study, trial, out.result, out.worker)
                    slot.final = True
                    ctx.session_done += 1
                    continue
                slot.last_error = out.error
                if self._count_failure(s, study, trial, slot, penalty):
                    ctx.session_done += 1
                else:
                    retry.append(slot)
            for slot in expired:
                if slot.final or slot.trial_id in seen:
                    continue
                trial = rows[slot.trial_id]
                if self._count_failure(s, study, trial, slot, penalty):
                    ctx.session_done += 1
                else:
                    retry.append(slot)
            progress = self._progress(study, ctx)
        if self.on_progress is not None:
            self.on_progress(progress)
        return retry, status

    def _count_failure(self, s: Any, study: Study, trial: Trial, slot: _Slot, penalty: float) -> bool:
        """Count a failed dispatch; True if the trial is now ``failed`` for good."""
        if trial.status in FINAL_TRIAL_STATUSES:
            slot.final = True
            return False
        trial.failures += 1
        trial.error = slot.last_error
        slot.failures = trial.failures
        slot.task_id = None
        slot.retry_alone = True  # isolate it: its chunk-mates must not fail with it
        if trial.failures >= self.max_attempts:
            fail_trial(s, study, trial, f"failed {trial.failures} times; last: {slot.last_error}", penalty)
            slot.final = True
            return True
        trial.status = "pending"
        return False

    def _progress(self, study: Study, ctx: _Ctx) -> Progress:
        elapsed = max(time.monotonic() - ctx.session_started, 1e-9)
        return Progress(
            study_id=study.id,
            n_done=study.n_done,
            n_failed=study.n_failed,
            max_evaluations=study.max_evaluations,
            best_cost=study.best_cost,
            active_seconds=study.active_seconds,
            max_active_seconds=study.max_active_seconds,
            evals_per_s=ctx.session_done / elapsed,
        )

    @staticmethod
    def _replan(study: Study, ctx: _Ctx) -> None:
        """With only a wall-time budget, re-plan budget-aware schedules (GWO's ``a``) from the rate.

        The plan is the evaluations done plus the remaining active seconds times the
        measured rate; it is saved in the optimizer state with the next ask.
        """
        replan = getattr(ctx.optimizer, "replan", None)
        if replan is None or study.max_evaluations is not None or not study.max_active_seconds:
            return
        if study.active_seconds <= 0 or study.n_done == 0:
            return
        rate = study.n_done / study.active_seconds
        remaining = max(study.max_active_seconds - study.active_seconds, 0.0)
        replan(max(1, int(study.n_done + remaining * rate)))

    @staticmethod
    def _tell(s: Any, study: Study, ctx: _Ctx, rows: list[Trial]) -> None:
        """Tell a finished generation in number order (inside the caller's fenced transaction)."""
        X = np.array([t.gains for t in rows], dtype=np.float64)
        costs = np.array([t.cost for t in rows], dtype=np.float64)
        ctx.optimizer.tell(X, costs)
        Scheduler._replan(study, ctx)
        study.told_generation = max(t.generation for t in rows)
        study.optimizer_state = ctx.optimizer.state()
