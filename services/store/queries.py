"""Read queries for dashboards, the API and the CLI.

Contract: every function takes an open session and returns snapshots (ORM
rows or plain dicts); none writes. Each is served by an index of
``services.store.models`` so it stays fast with a million trials:
trials by ``(study_id, number)`` (unique), ``(study_id, status)`` and
``(study_id, cost)``; studies by status, campaign, owner, creation time.
"""

from __future__ import annotations

from typing import Any, Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from services.store.models import Controller, Study, Trial

MAX_PAGE = 1000


def _page(limit: int, offset: int) -> tuple[int, int]:
    if limit < 1 or limit > MAX_PAGE:
        raise ValueError(f"limit must be in [1, {MAX_PAGE}], got {limit}")
    if offset < 0:
        raise ValueError(f"offset must be >= 0, got {offset}")
    return limit, offset


def list_studies(
    session: Session,
    *,
    status: str | None = None,
    algorithm: str | None = None,
    campaign_id: int | None = None,
    owner_key_id: int | None = None,
    limit: int = 50,
    offset: int = 0,
) -> tuple[list[Study], int]:
    """Studies, newest first, with optional filters; returns ``(page, total)``."""
    limit, offset = _page(limit, offset)
    stmt = select(Study)
    if status is not None:
        stmt = stmt.where(Study.status == status)
    if algorithm is not None:
        stmt = stmt.where(Study.algorithm == algorithm)
    if campaign_id is not None:
        stmt = stmt.where(Study.campaign_id == campaign_id)
    if owner_key_id is not None:
        stmt = stmt.where(Study.owner_key_id == owner_key_id)
    total = session.scalar(select(func.count()).select_from(stmt.subquery())) or 0
    rows = session.scalars(
        stmt.order_by(Study.created_at.desc(), Study.id.desc()).limit(limit).offset(offset)
    )
    return list(rows), int(total)


def study_progress(study: Study) -> dict[str, Any]:
    """Progress of a study from its row alone (no trial scan).

    Returns:
        ``n_done`` (complete + failed), ``n_complete``, ``n_failed``,
        ``max_evaluations``, ``fraction`` (of the tightest budget, or None),
        ``active_seconds``, ``evals_per_s`` (over active time), ``eta_s`` (None if
        unknown), ``best_cost``, ``best_trial_id``.
    """
    done = study.n_complete + study.n_failed
    rate = done / study.active_seconds if study.active_seconds > 0 else 0.0
    fractions = []
    if study.max_evaluations:
        fractions.append(done / study.max_evaluations)
    if study.max_active_seconds:
        fractions.append(study.active_seconds / study.max_active_seconds)
    fraction = min(max(fractions), 1.0) if fractions else None
    eta: float | None = None
    if study.status in ("completed", "failed", "cancelled"):
        eta = 0.0
    else:
        etas = []
        if study.max_evaluations and rate > 0:
            etas.append(max(study.max_evaluations - done, 0) / rate)
        if study.max_active_seconds:
            etas.append(max(study.max_active_seconds - study.active_seconds, 0.0))
        eta = min(etas) if etas else None
    return {
        "n_done": done,
        "n_complete": study.n_complete,
        "n_failed": study.n_failed,
        "max_evaluations": study.max_evaluations,
        "fraction": fraction,
        "active_seconds": study.active_seconds,
        "evals_per_s": rate,
        "eta_s": eta,
        "best_cost": study.best_cost,
        "best_trial_id": study.best_trial_id,
    }


def list_trials(
    session: Session,
    study_id: int,
    *,
    sort: Literal["number", "cost"] = "number",
    descending: bool = False,
    status: str | None = None,
    limit: int = 100,
    offset: int = 0,
) -> list[Trial]:
    """A page of a study's trials sorted by number or cost (ties by number)."""
    limit, offset = _page(limit, offset)
    if sort not in ("number", "cost"):
        raise ValueError(f"sort must be 'number' or 'cost', got {sort!r}")
    key = Trial.number if sort == "number" else Trial.cost
    stmt = select(Trial).where(Trial.study_id == study_id)
    if status is not None:
        stmt = stmt.where(Trial.status == status)
    if sort == "cost":
        stmt = stmt.where(Trial.cost.is_not(None))
    order = [key.desc(), Trial.number.desc()] if descending else [key, Trial.number]
    return list(session.scalars(stmt.order_by(*order).limit(limit).offset(offset)))


def count_trials(session: Session, study_id: int, status: str | None = None) -> int:
    """Number of trials of a study (optionally with one status)."""
    stmt = select(func.count()).select_from(Trial).where(Trial.study_id == study_id)
    if status is not None:
        stmt = stmt.where(Trial.status == status)
    return int(session.scalar(stmt) or 0)


def get_trial(session: Session, trial_id: int) -> Trial | None:
    """One trial by id."""
    return session.get(Trial, trial_id)


def convergence(
    session: Session,
    study_id: int,
    *,
    x: Literal["evaluations", "wall_time"] = "evaluations",
    points: int = 200,
) -> list[dict[str, float]]:
    """Best cost so far against evaluations or active wall time, at most ``points`` points.

    Only the trials that improve the best are returned by the database (a
    window ``MIN`` over the number order), so the answer is small even for a
    million trials; it is then thinned to ``points`` keeping the first and last.

    Returns:
        ``[{"evaluations": n, "wall_time_s": t, "best_cost": c, "trial_number": k}, ...]``.
    """
    if x not in ("evaluations", "wall_time"):
        raise ValueError(f"x must be 'evaluations' or 'wall_time', got {x!r}")
    if not 2 <= points <= 10_000:
        raise ValueError(f"points must be in [2, 10000], got {points}")
    prev_best = func.min(Trial.cost).over(order_by=Trial.number, rows=(None, -1)).label("prev_best")
    inner = (
        select(Trial.number, Trial.cost, Trial.elapsed_s, prev_best)
        .where(Trial.study_id == study_id, Trial.status == "complete")
        .subquery()
    )
    rows = session.execute(
        select(inner.c.number, inner.c.cost, inner.c.elapsed_s)
        .where((inner.c.prev_best.is_(None)) | (inner.c.cost < inner.c.prev_best))
        .order_by(inner.c.number)
    ).all()
    out = [
        {
            "evaluations": float(n + 1),
            "wall_time_s": float(t or 0.0),
            "best_cost": float(c),
            "trial_number": n,
        }
        for n, c, t in rows
    ]
    if len(out) > points:
        step = (len(out) - 1) / (points - 1)
        out = [out[round(i * step)] for i in range(points)]
    return out


def best_trial(session: Session, study_id: int) -> Trial | None:
    """The complete trial with the lowest cost (ties: lowest number)."""
    return session.scalar(
        select(Trial)
        .where(Trial.study_id == study_id, Trial.status == "complete")
        .order_by(Trial.cost, Trial.number)
        .limit(1)
    )


def warm_start_trial(session: Session, study: Study) -> Trial | None:
    """The trial that evaluated the study's warm start (the first one asked), if any."""
    if study.warm_start_gains is None:
        return None
    first = session.scalar(select(Trial).where(Trial.study_id == study.id, Trial.number == 0))
    if first is not None and first.status == "complete":
        return first
    return None


def list_controllers(session: Session, *, limit: int = 100, offset: int = 0) -> list[Controller]:
    """Controllers, oldest first."""
    limit, offset = _page(limit, offset)
    return list(session.scalars(select(Controller).order_by(Controller.id).limit(limit).offset(offset)))
