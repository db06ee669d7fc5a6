"""Convergence curves of stored studies: best-so-far cost against evaluations or active time.

Served by the `(study_id, number)` and `(study_id, status)` indexes, and by an in-process cache of
each study's finished prefix (see `_CurveCache`), so that a dashboard polling a study of 100,000
trials costs a few index lookups per request.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from api.convergence import Step, downsample_steps
from api.errors import NotFound
from api.schemas.studies import ConvergencePoint, ConvergencePublic
from api.service.trials import status_in
from services.store.db import Store
from services.store.models import Study, Trial


def _order_key(x: str):
    if x == "evaluations":
        return lambda r: (r[0],)
    return lambda r: (r[2] if r[2] is not None else 0.0, r[0])


def _strict_improvements(
    rows: list[tuple[int, float, float | None]], x: str
) -> list[tuple[int, float, float | None]]:
    out: list[tuple[int, float, float | None]] = []
    best = None
    for r in sorted(rows, key=_order_key(x)):
        if best is None or r[1] < best:
            best = r[1]
            out.append(r)
    return out


def _window_improvements(
    session: Session, study_id: int, x: str, upto: int
) -> list[tuple[int, float, float | None]]:
    """Improvements among the complete trials numbered <= `upto`, in one window query.

    The database keeps, per trial, the minimum cost of all earlier ones and returns only the rows
    that beat it, so a study of 100,000 trials sends back a few dozen rows.
    """
    order = (Trial.number,) if x == "evaluations" else (func.coalesce(Trial.elapsed_s, 0.0), Trial.number)
    prev_best = func.min(Trial.cost).over(order_by=order, rows=(None, -1)).label("prev_best")
    inner = (
        select(Trial.number, Trial.cost, Trial.elapsed_s, prev_best)
        .where(
            Trial.study_id == study_id,
            Trial.number <= upto,
            status_in("complete"),
            Trial.cost.is_not(None),
        )
        .subquery()
    )
    stmt = select(inner.c.number, inner.c.cost, inner.c.elapsed_s).where(
        (inner.c.prev_best.is_(None)) | (inner.c.cost < inner.c.prev_best)
    )
    return [(int(r.number), float(r.cost), r.elapsed_s) for r in session.execute(stmt)]


def _complete_rows(
    session: Session, study_id: int, lo: int, hi: int | None
) -> list[tuple[int, float, float | None]]:
    """Complete trials numbered in (lo, hi] (hi None: no upper bound)."""
    where = [Trial.study_id == study_id, Trial.number > lo, status_in("complete"), Trial.cost.is_not(None)]
    if hi is not None:
        where.append(Trial.number <= hi)
    stmt = select(Trial.number, Trial.cost, Trial.elapsed_s).where(*where)
    return [(int(r.number), float(r.cost), r.elapsed_s) for r in session.execute(stmt)]


class _CurveCache:
    """Improvements of each study's finished prefix of trials, extended incrementally.

    Finished trials are final (store contract), so the improvements among trials numbered up to the
    first unfinished one never change; each request only reads the trials past that watermark (a
    batch or so for a running study, nothing for a finished one). The union of the cached
    improvements and the newer trials contains every improvement of the whole set, because a trial
    that was beaten by an earlier one stays beaten. Keyed by (study id, created_at), so a deleted
    study whose id is reused never sees another study's curve.
    """

    def __init__(self, size: int = 512) -> None:
        self.size = size
        self._data: OrderedDict[tuple[int, Any, str], tuple[int, list[tuple[int, float, float | None]]]] = (
            OrderedDict()
        )
        self._lock = threading.Lock()

    def get(self, key: tuple[int, Any, str]) -> tuple[int, list[tuple[int, float, float | None]]] | None:
        with self._lock:
            value = self._data.get(key)
            if value is not None:
                self._data.move_to_end(key)
            return value

    def put(
        self, key: tuple[int, Any, str], watermark: int, steps: list[tuple[int, float, float | None]]
    ) -> None:
        with self._lock:
            old = self._data.get(key)
            if old is None or old[0] <= watermark:
                self._data[key] = (watermark, steps)
                self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)


_CURVES = _CurveCache()


def _improvements(
    session: Session, study: Any, x: str
) -> tuple[list[tuple[int, float, float | None]], int | None]:
    """All improvements of a study's complete trials in `x` order, and the last finished number."""
    first_open = session.scalar(
        select(func.min(Trial.number)).where(Trial.study_id == study.id, status_in("pending", "running"))
    )
    last_done = session.scalar(
        select(func.max(Trial.number)).where(Trial.study_id == study.id, status_in("complete", "failed"))
    )
    if last_done is None:
        return [], None
    watermark = (first_open - 1) if first_open is not None else last_done
    key = (study.id, study.created_at, x)
    cached = _CURVES.get(key)
    if cached is None:
        prefix = _window_improvements(session, study.id, x, watermark) if watermark >= 0 else []
    elif cached[0] < watermark:
        prefix = _strict_improvements(cached[1] + _complete_rows(session, study.id, cached[0], watermark), x)
    else:
        watermark, prefix = cached
    _CURVES.put(key, watermark, prefix)
    tail = _complete_rows(session, study.id, watermark, None)
    rows = _strict_improvements(prefix + tail, x) if tail else prefix
    return rows, last_done


def convergence(
    store: Store, study_id: int, x: Literal["evaluations", "wall_time"], points: int
) -> ConvergencePublic:
    """Best-so-far cost against evaluations (trial number + 1) or active seconds, downsampled.

    Raises:
        NotFound: no such study.
    """
    with store.transaction() as session:
        study = session.execute(
            select(Study.id, Study.created_at, Study.n_complete, Study.n_failed, Study.active_seconds).where(
                Study.id == study_id
            )
        ).one_or_none()
        if study is None:
            raise NotFound(f"study {study_id} not found")
        rows, last_done = _improvements(session, study, x)
    done = study.n_complete + study.n_failed
    if x == "evaluations":
        steps = [Step(n + 1.0, c, n) for n, c, _ in rows]
        x_end = float(last_done) + 1.0 if rows else None
    else:
        steps = [Step(float(e or 0.0), c, n) for n, c, e in rows]
        x_end = float(study.active_seconds or 0.0) if rows else None
    kept = downsample_steps(steps, points, x_end=x_end)
    return ConvergencePublic(
        study_id=study_id,
        x=x,
        x_unit="evaluations" if x == "evaluations" else "s",
        evaluations_done=done,
        improvements=len(steps),
        points=[ConvergencePoint(x=s.x, best_cost=s.best_cost, trial_number=s.trial_number) for s in kept],
    )
