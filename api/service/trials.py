"""Trial queries: one trial, and a study's trials (sorted, filtered, field-selected).

Served by the indexes of `services/store/models.py`: `(study_id, number)` for the listing by
number, `(study_id, cost)` for the listing by cost, `(study_id, status)` for status filters.
"""

from __future__ import annotations

from typing import Any, Literal

from sqlalchemy import func, literal_column, select
from sqlalchemy.orm import Session

from api.errors import NotFound
from api.gains import to_named
from api.schemas.trials import TRIAL_ROW_FIELDS
from api.service.views import indicators_of, terms_of
from services.store.db import Store
from services.store.models import METRIC_NAMES, TERM_NAMES, TRIAL_STATUSES, Study, Trial

TrialSort = Literal["number", "-number", "cost", "-cost"]


def status_in(*statuses: str) -> Any:
    """`trials.status IN (...)` with the statuses written into the SQL, not bound.

    NOTE: psycopg prepares a statement after a few executions and PostgreSQL may then switch to a
    generic plan, which cannot see that a bound status is rare (say `pending` among 100,000
    `complete` trials) and scans the whole study. Literal statuses keep the planner's statistics
    in play. The values come from the fixed set of trial statuses, never from user text.
    """
    for st in statuses:
        if st not in TRIAL_STATUSES:
            raise ValueError(f"status: unknown trial status {st!r}")
    return Trial.status.in_([literal_column(f"'{st}'") for st in statuses])


# Which columns each selectable field needs.
_FIELD_COLUMNS: dict[str, tuple[str, ...]] = {
    "id": ("id",),
    "number": ("number",),
    "generation": ("generation",),
    "status": ("status",),
    "seed": ("seed",),
    "cost": ("cost",),
    "gains": ("gains",),
    "terms": TERM_NAMES,
    "indicators": METRIC_NAMES,
    "abort_reason": ("abort_reason",),
    "attempts": ("attempts",),
    "worker": ("worker",),
    "completed_at": ("completed_at",),
    "elapsed_s": ("elapsed_s",),
}
DEFAULT_FIELDS = ("id", "number", "generation", "status", "cost", "completed_at")


def get_trial(store: Store, trial_id: int) -> Trial:
    """One trial.

    Raises:
        NotFound: no such trial.
    """
    with store.transaction() as session:
        trial = session.get(Trial, trial_id)
    if trial is None:
        raise NotFound(f"trial {trial_id} not found")
    return trial


def _count_trials(session: Session, study_id: int, status: str | None) -> int:
    """Trials of a study (with a status), from the study's counters plus the few unfinished ones.

    The counters move in the same transaction as the trials (store contract), so this is exact
    without counting 100,000 index entries on every page.

    Raises:
        NotFound: no such study.
    """
    row = session.execute(select(Study.n_complete, Study.n_failed).where(Study.id == study_id)).one_or_none()
    if row is None:
        raise NotFound(f"study {study_id} not found")
    if status == "complete":
        return int(row.n_complete)
    if status == "failed":
        return int(row.n_failed)
    open_states = (status,) if status is not None else ("pending", "running")
    n_open = session.scalar(
        select(func.count()).select_from(Trial).where(Trial.study_id == study_id, status_in(*open_states))
    )
    return int(n_open or 0) + (0 if status is not None else int(row.n_complete + row.n_failed))


def list_trials(
    store: Store,
    study_id: int,
    *,
    sort: TrialSort,
    status: str | None,
    fields: tuple[str, ...],
    limit: int,
    offset: int,
) -> tuple[list[dict[str, Any]], int]:
    """A page of a study's trials as dicts holding only `fields`, and the number matching.

    Raises:
        NotFound: no such study.
    """
    names = sorted({c for f in fields for c in _FIELD_COLUMNS[f]})
    cols = [getattr(Trial, c) for c in names]
    where = [Trial.study_id == study_id]
    if status is not None:
        where.append(status_in(status))
    order = {
        "number": (Trial.number.asc(),),
        "-number": (Trial.number.desc(),),
        # Unfinished trials have no cost; they sort last either way.
        "cost": (Trial.cost.asc().nulls_last(), Trial.number.asc()),
        "-cost": (Trial.cost.desc().nulls_last(), Trial.number.asc()),
    }[sort]
    with store.transaction() as session:
        count = _count_trials(session, study_id, status)
        rows = session.execute(select(*cols).where(*where).order_by(*order).limit(limit).offset(offset)).all()
    out = []
    for row in rows:
        item: dict[str, Any] = {}
        for f in fields:
            if f == "terms":
                item[f] = terms_of(row)
            elif f == "indicators":
                item[f] = indicators_of(row)
            elif f == "gains":
                item[f] = to_named(row.gains)
            else:
                item[f] = getattr(row, f)
        out.append(item)
    return out, int(count)


def parse_fields(text: str | None) -> tuple[str, ...]:
    """`"number,cost"` -> `("number", "cost")`; None -> the default fields.

    Raises:
        ValueError: naming the unknown field.
    """
    if text is None or not text.strip():
        return DEFAULT_FIELDS
    fields = tuple(dict.fromkeys(f.strip() for f in text.split(",") if f.strip()))
    unknown = [f for f in fields if f not in TRIAL_ROW_FIELDS]
    if unknown:
        raise ValueError(f"unknown field(s) {', '.join(unknown)}; choose from {', '.join(TRIAL_ROW_FIELDS)}")
    return fields or DEFAULT_FIELDS
