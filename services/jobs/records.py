"""The database steps of a flight's life, each inside the caller's transaction.

Every change of a flight is a compare-and-set on what the writer last saw (status, claimant,
attempts), so several schedulers on one PostgreSQL database never both win a claim, and a
finished flight (``complete`` or ``failed``) is never written again. When the last flight of
an evaluation becomes final, the evaluation is written from them (``finish_evaluation``),
under a row lock, so two schedulers finishing its last two seeds at once cannot both miss it.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from hushtune.names import FINAL_EVALUATION_STATUSES, EvaluationStatus
from services.jobs.aggregate import aggregate, mean
from services.liveness import is_gone
from services.store.models import Controller, ControllerEvaluation, Flight, utcnow

RESULT_PARTS: tuple[str, ...] = ("evaluation", "trace", "noise_map")
"""The parts of a ``flight`` product result (docs/contracts.md, "Flight product")."""


@dataclass(frozen=True)
class Claimed:
    """A flight this scheduler won: what to send, and the dispatch it belongs to."""

    flight_id: int
    evaluation_id: int
    seed: int
    attempts: int


def queued(session: Session, limit: int) -> list[int]:
    """The ids of up to ``limit`` queued flights, oldest first (a read: the claim's cheap look)."""
    return list(
        session.scalars(
            select(Flight.id).where(Flight.status == EvaluationStatus.QUEUED).order_by(Flight.id).limit(limit)
        )
    )


def claim(session: Session, name: str, ids: Sequence[int], deadline_s: float) -> list[Claimed]:
    """Claim the flights ``ids`` (seen queued by `queued`) that are still queued, for ``name``.

    The claim is one ``UPDATE ... WHERE status = 'queued'``: a row another scheduler took
    since the look is skipped, never taken twice. Their evaluations go ``running``.
    """
    if not ids:
        return []
    now = utcnow()
    won = session.execute(
        update(Flight)
        .where(Flight.id.in_(list(ids)), Flight.status == EvaluationStatus.QUEUED)
        .values(
            status=EvaluationStatus.RUNNING,
            attempts=Flight.attempts + 1,
            claimed_by=name,
            task_id=None,
            dispatched_at=now,
            deadline_at=now + dt.timedelta(seconds=deadline_s),
            heartbeat_at=now,
        )
        .returning(Flight.id, Flight.evaluation_id, Flight.seed, Flight.attempts)
        .execution_options(synchronize_session=False)
    ).all()
    # One evaluation at a time, in id order: the same lock order as `finish_evaluation`.
    for evaluation_id in sorted({int(r.evaluation_id) for r in won}):
        session.execute(
            update(ControllerEvaluation)
            .where(
                ControllerEvaluation.id == evaluation_id,
                ControllerEvaluation.status == EvaluationStatus.QUEUED,
            )
            .values(status=EvaluationStatus.RUNNING)
            .execution_options(synchronize_session=False)
        )
    out = [Claimed(int(r.id), int(r.evaluation_id), int(r.seed), int(r.attempts)) for r in won]
    return sorted(out, key=lambda c: c.flight_id)


def work_of(session: Session, evaluation_ids: Sequence[int]) -> dict[int, tuple[dict[str, Any], list[float]]]:
    """``{evaluation id: (scenario dict, controller gains)}``: what a flight of each is flown on."""
    rows = session.execute(
        select(ControllerEvaluation.id, ControllerEvaluation.scenario, Controller.gains)
        .join(Controller, Controller.id == ControllerEvaluation.controller_id)
        .where(ControllerEvaluation.id.in_(list(evaluation_ids)))
    ).all()
    return {int(r.id): (dict(r.scenario), [float(g) for g in r.gains]) for r in rows}


def record_tasks(session: Session, name: str, tasks: dict[int, str]) -> None:
    """Store the task each claimed flight was sent in (skipped if the claim moved on)."""
    for flight_id, task_id in tasks.items():
        session.execute(
            update(Flight)
            .where(
                Flight.id == flight_id,
                Flight.status == EvaluationStatus.RUNNING,
                Flight.claimed_by == name,
            )
            .values(task_id=task_id)
            .execution_options(synchronize_session=False)
        )


def heartbeat(session: Session, name: str, flight_ids: Sequence[int]) -> None:
    """Renew this scheduler's claim on ``flight_ids`` (others treat a silent claimant as dead)."""
    if not flight_ids:
        return
    session.execute(
        update(Flight)
        .where(
            Flight.id.in_(list(flight_ids)),
            Flight.status == EvaluationStatus.RUNNING,
            Flight.claimed_by == name,
        )
        .values(heartbeat_at=utcnow())
        .execution_options(synchronize_session=False)
    )


def check_result(result: Any) -> dict[str, Any]:
    """The parts of a ``flight`` result, checked for shape.

    Raises:
        ValueError: a part is missing or is not an object, or the evaluation has no cost.
    """
    if not isinstance(result, dict):
        raise ValueError("malformed flight result: not an object")
    for part in RESULT_PARTS:
        if not isinstance(result.get(part), dict):
            raise ValueError(f"malformed flight result: no {part}")
    if not isinstance(result["evaluation"].get("cost"), (int, float)):
        raise ValueError("malformed flight result: evaluation without a cost")
    return {part: result[part] for part in RESULT_PARTS}


def complete(
    session: Session, flight_id: int, parts: dict[str, Any], task_id: str, worker: str | None
) -> bool:
    """Store a flight's result unless it is final already; True if this call stored it.

    A result is accepted from any dispatch of the flight, even a superseded one or one that
    arrives after the flight was queued again: the simulator is deterministic, so every
    dispatch of a flight computes the same result.
    """
    evaluation = parts["evaluation"]
    won = session.execute(
        update(Flight)
        .where(Flight.id == flight_id, Flight.status.not_in(FINAL_EVALUATION_STATUSES))
        .values(
            status=EvaluationStatus.COMPLETE,
            evaluation=evaluation,
            trace=parts["trace"],
            noise_map=parts["noise_map"],
            cost=float(evaluation["cost"]),
            abort_reason=evaluation.get("abort_reason"),
            task_id=task_id,
            worker=worker,
            error=None,
            completed_at=utcnow(),
        )
        .returning(Flight.id)
        .execution_options(synchronize_session=False)
    ).first()
    return won is not None


def end_dispatch(
    session: Session,
    flight_id: int,
    *,
    claimed_by: str | None,
    attempts: int,
    reason: str,
    max_attempts: int,
) -> EvaluationStatus | None:
    """End a dispatch that brought no result: queue the flight again, or fail it for good.

    Only the dispatch the caller saw (``claimed_by`` and ``attempts``) is ended, so a claim
    another scheduler has taken since, or a flight that finished meanwhile, is left alone.

    Returns:
        ``queued`` or ``failed`` (the flight's new status), or None if the dispatch had moved on.
    """
    status = EvaluationStatus.FAILED if attempts >= max_attempts else EvaluationStatus.QUEUED
    values: dict[str, Any] = {"status": status, "claimed_by": None, "deadline_at": None, "heartbeat_at": None}
    if status == EvaluationStatus.FAILED:
        values.update(error=f"failed {attempts} times; last: {reason}"[:4000], completed_at=utcnow())
    else:
        values.update(error=reason[:4000], task_id=None)
    won = session.execute(
        update(Flight)
        .where(*_held(flight_id, claimed_by, attempts))
        .values(**values)
        .returning(Flight.id)
        .execution_options(synchronize_session=False)
    ).first()
    return status if won is not None else None


def abandoned(
    session: Session, name: str, heartbeat_ttl_s: float, mine: Sequence[int]
) -> list[tuple[int, str | None, int, str]]:
    """Running flights whose deadline passed, whose claimant stopped beating, or is gone (not ``mine``).

    A claimant that is gone (``services.liveness.is_gone``: a crashed process of this host)
    is not waited for: its flights go back to the queue on the first sweep of a successor.

    Returns:
        ``(flight id, claimant, attempts, reason)`` for each, to end with `end_dispatch`.
    """
    now = utcnow()
    silent = now - dt.timedelta(seconds=heartbeat_ttl_s)
    rows = session.execute(
        select(Flight.id, Flight.claimed_by, Flight.attempts, Flight.deadline_at, Flight.heartbeat_at).where(
            Flight.status == EvaluationStatus.RUNNING
        )
    ).all()
    out = []
    own = set(mine)
    verdicts: dict[str | None, bool] = {}
    for r in rows:
        if r.id in own:
            continue  # this scheduler tracks it (its own deadline applies)
        if r.claimed_by not in verdicts:
            verdicts[r.claimed_by] = r.claimed_by != name and is_gone(r.claimed_by)
        if r.deadline_at is not None and r.deadline_at < now:
            reason = "no result before the flight's deadline"
        elif verdicts[r.claimed_by]:
            reason = f"scheduler {r.claimed_by} is gone"
        elif r.heartbeat_at is not None and r.heartbeat_at >= silent:
            continue  # a live claim
        elif r.claimed_by == name:
            reason = "this scheduler lost track of the dispatch"
        else:
            reason = f"scheduler {r.claimed_by} stopped (no heartbeat for {heartbeat_ttl_s:g} s)"
        out.append((int(r.id), r.claimed_by, int(r.attempts), reason))
    return out


def _held(flight_id: int, claimed_by: str | None, attempts: int) -> tuple[Any, ...]:
    """The conditions of "this dispatch of the flight is still the caller's" (fencing)."""
    return (
        Flight.id == flight_id,
        Flight.status == EvaluationStatus.RUNNING,
        Flight.claimed_by == claimed_by,
        Flight.attempts == attempts,
    )


def hand_back(session: Session, flight_id: int, *, claimed_by: str, attempts: int) -> bool:
    """Queue a claimed flight again without counting the dispatch (a graceful stop, not a failure).

    Like `end_dispatch`, only the dispatch the caller holds is touched. Returns True if it was.
    """
    won = session.execute(
        update(Flight)
        .where(*_held(flight_id, claimed_by, attempts))
        .values(
            status=EvaluationStatus.QUEUED,
            attempts=Flight.attempts - 1,
            claimed_by=None,
            task_id=None,
            deadline_at=None,
            heartbeat_at=None,
        )
        .returning(Flight.id)
        .execution_options(synchronize_session=False)
    ).first()
    return won is not None


def finish_evaluation(session: Session, evaluation_id: int) -> EvaluationStatus | None:
    """Write the evaluation from its flights if every flight is final and it is not; else nothing.

    Complete: the mean over seeds of every term and metric (`aggregate`), the unrounded mean
    of waypoints reached, and the mean SPL at the receivers of the first seed's noise map.
    Failed: the first failed seed and its reason.

    Returns:
        The status written, or None if the evaluation was not (or could not yet be) finished.
    """
    ev = session.scalar(
        select(ControllerEvaluation).where(ControllerEvaluation.id == evaluation_id).with_for_update()
    )
    if ev is None or ev.status in FINAL_EVALUATION_STATUSES:
        return None
    flights = session.execute(
        select(Flight.number, Flight.seed, Flight.status, Flight.error, Flight.evaluation)
        .where(Flight.evaluation_id == evaluation_id)
        .order_by(Flight.number)
    ).all()
    if not flights or any(f.status not in FINAL_EVALUATION_STATUSES for f in flights):
        return None
    failed = [f for f in flights if f.status == EvaluationStatus.FAILED]
    if failed:
        ev.status = EvaluationStatus.FAILED
        ev.error = f"seed {failed[0].seed}: {failed[0].error}"[:4000]
    else:
        results = [dict(f.evaluation) for f in flights]
        for column, value in aggregate(results).items():
            setattr(ev, column, value)
        ev.mean_waypoints_reached = mean(e.get("metrics", {}).get("waypoints_reached") for e in results)
        first_map = session.scalar(
            select(Flight.noise_map).where(Flight.evaluation_id == evaluation_id, Flight.number == 0)
        )
        spl = (first_map or {}).get("mean_spl_db")
        ev.mean_spl_receivers_db = float(spl) if isinstance(spl, (int, float)) else None
        ev.status = EvaluationStatus.COMPLETE
    ev.completed_at = utcnow()
    return EvaluationStatus(ev.status)
