"""Every read of the study database the API and the CLI issue, in one place.

Contract: every function takes an open session (``Store.transaction()``) and returns snapshots
(ORM rows, ``Row`` tuples or plain values); none writes, none raises a domain error (a missing
row is ``None``; the caller decides what that means). Each query is served by an index of
``services.store.models`` so it stays fast with a million trials: trials by ``(study_id,
number)`` (unique), ``(study_id, status)`` and ``(study_id, cost)``; studies by status,
campaign, owner and creation time; controllers and missions by their unique names.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

from sqlalchemy import ColumnElement, func, literal_column, or_, select, text
from sqlalchemy.orm import Session, aliased

from hushtune.limits import INT32_MAX as MAX_ROW_ID
from hushtune.names import (
    ABORT_NAMES,
    EvaluationStatus,
    StudyStatus,
    TrialStatus,
)
from services.store.models import (
    METRIC_NAMES,
    TERM_NAMES,
    TRIAL_SORT_COLUMNS,
    TRIAL_STATUSES,
    ApiKey,
    Campaign,
    Controller,
    ControllerEvaluation,
    Mission,
    Study,
    Trial,
)

ZIEGLER_NICHOLS_CONTROLLER = "ziegler-nichols"
"""The fixed name of the stored automated Ziegler-Nichols controller (source ``ziegler-nichols``)."""

ConvergenceX = Literal["evaluations", "wall_time"]
ResultRow = Any
"""A SQLAlchemy ``Row`` of selected columns, read by attribute (``row.id``, ``row.status``)."""
Improvement = tuple[int, float, float | None]
"""A trial that improved the best so far: ``(number, cost, elapsed_s)``."""
CostRow = tuple[int, float, float | None, str | None]
"""A complete trial in the convergence scatter: ``(number, cost, elapsed_s, abort_reason)``."""


"""Largest id an ``Integer`` primary key holds on PostgreSQL: a larger one names no row."""


def ping(session: Session) -> None:
    """A round trip to the database (raises the driver's error when it is unreachable)."""
    session.execute(text("SELECT 1"))


# --- studies ------------------------------------------------------------------------------------

STUDY_LISTING_COLUMNS = (
    Study.id,
    Study.name,
    Study.algorithm,
    Study.status,
    Study.stop_reason,
    Study.error,  # a failed study's reason, which every listing shows
    Study.owner_key_id,
    Study.campaign_id,
    Study.created_at,
    Study.n_complete,
    Study.n_failed,
    Study.n_cached,
    Study.max_evaluations,
    Study.max_active_seconds,
    Study.target_cost,
    Study.active_seconds,
    Study.best_cost,
    Study.best_trial_id,
    Study.lease_owner,
)
"""What a listing shows: no spec, scenario or optimizer state (those can be large)."""


def get_study(session: Session, study_id: int) -> Study | None:
    """One study by id (an id out of the column's range names none)."""
    return session.get(Study, study_id) if 1 <= study_id <= MAX_ROW_ID else None


def list_studies(
    session: Session,
    *,
    status: str | None = None,
    algorithm: str | None = None,
    campaign_id: int | None = None,
    owner_key_id: int | None = None,
    limit: int = 50,
    offset: int = 0,
) -> tuple[list[ResultRow], int]:
    """Studies matching the filters, newest first (``STUDY_LISTING_COLUMNS``), and their total."""
    where: list[ColumnElement[bool]] = []
    if status is not None:
        where.append(Study.status == status)
    if algorithm is not None:
        where.append(Study.algorithm == algorithm)
    if campaign_id is not None:
        where.append(Study.campaign_id == campaign_id)
    if owner_key_id is not None:
        where.append(Study.owner_key_id == owner_key_id)
    count = session.scalar(select(func.count()).select_from(Study).where(*where)) or 0
    rows = session.execute(
        select(*STUDY_LISTING_COLUMNS)
        .where(*where)
        .order_by(Study.created_at.desc(), Study.id.desc())
        .limit(limit)
        .offset(offset)
    ).all()
    return list(rows), int(count)


def count_unfinished_studies(session: Session, owner_key_id: int) -> int:
    """Studies of one key that are queued, running or paused."""
    unfinished = (StudyStatus.QUEUED, StudyStatus.RUNNING, StudyStatus.PAUSED)
    stmt = (
        select(func.count())
        .select_from(Study)
        .where(Study.owner_key_id == owner_key_id, Study.status.in_([str(s) for s in unfinished]))
    )
    return int(session.scalar(stmt) or 0)


def count_unfinished_evaluations(session: Session, owner_key_id: int) -> int:
    """Controller evaluations of one key that are queued or running."""
    unfinished = (EvaluationStatus.QUEUED, EvaluationStatus.RUNNING)
    stmt = (
        select(func.count())
        .select_from(ControllerEvaluation)
        .where(
            ControllerEvaluation.owner_key_id == owner_key_id,
            ControllerEvaluation.status.in_([str(s) for s in unfinished]),
        )
    )
    return int(session.scalar(stmt) or 0)


def lock_api_key(session: Session, key_id: int) -> None:
    """Lock one key's row until the caller's transaction ends.

    A quota check counts a key's work and then inserts; two requests of one key doing that at
    once would both see room for one more. Holding the key's row (``SELECT ... FOR UPDATE`` on
    PostgreSQL) makes them check in turn; on SQLite a write transaction already holds the
    database's one write lock (``BEGIN IMMEDIATE``), so the clause is not needed there.
    """
    session.execute(select(ApiKey.id).where(ApiKey.id == key_id).with_for_update())


def find_studies_named(session: Session, name: str, limit: int = 20) -> list[Study]:
    """The newest studies with this name (``hushtune tune`` resumes the one with the same spec)."""
    return list(
        session.scalars(select(Study).where(Study.name == name).order_by(Study.id.desc()).limit(limit))
    )


# --- trials -------------------------------------------------------------------------------------


def status_in(*statuses: str) -> ColumnElement[bool]:
    """``trials.status IN (...)`` with the statuses written into the SQL, not bound.

    NOTE: psycopg prepares a statement after a few executions and PostgreSQL may then switch to a
    generic plan, which cannot see that a bound status is rare (say ``pending`` among 100,000
    ``complete`` trials) and scans the whole study. Literal statuses keep the planner's statistics
    in play. The values come from the fixed set of trial statuses, never from user text.

    Raises:
        ValueError: a status that is not a trial status.
    """
    for st in statuses:
        if st not in TRIAL_STATUSES:
            raise ValueError(f"status: unknown trial status {st!r}")
    return Trial.status.in_([literal_column(f"'{st}'") for st in statuses])


def get_trial(session: Session, trial_id: int) -> Trial | None:
    """One trial by id."""
    return session.get(Trial, trial_id)


def trial_number(session: Session, trial_id: int | None) -> int | None:
    """The number of a trial (a study's best, say), or None."""
    if trial_id is None:
        return None
    return session.scalar(select(Trial.number).where(Trial.id == trial_id))


def best_trial(session: Session, study_id: int) -> Trial | None:
    """The complete trial with the lowest cost (ties: the lowest number).

    The one definition of a study's best trial: the scheduler stores it as the best controller
    (``services.studies.records``) and every report reads it through here.
    """
    return session.scalar(
        select(Trial)
        .where(Trial.study_id == study_id, status_in(TrialStatus.COMPLETE), Trial.cost.is_not(None))
        .order_by(Trial.cost.asc(), Trial.number.asc())
        .limit(1)
    )


def count_trials(session: Session, study_id: int, status: str | None = None) -> int | None:
    """Trials of a study (with a status), from the study's counters plus the few unfinished ones.

    The counters move in the same transaction as the trials (store contract), so this is exact
    without counting 100,000 index entries on every page.

    Returns:
        The count, or None when there is no such study.
    """
    row = session.execute(select(Study.n_complete, Study.n_failed).where(Study.id == study_id)).one_or_none()
    if row is None:
        return None
    if status == TrialStatus.COMPLETE:
        return int(row.n_complete)
    if status == TrialStatus.FAILED:
        return int(row.n_failed)
    open_states = (status,) if status is not None else (TrialStatus.PENDING, TrialStatus.RUNNING)
    n_open = session.scalar(
        select(func.count()).select_from(Trial).where(Trial.study_id == study_id, status_in(*open_states))
    )
    return int(n_open or 0) + (0 if status is not None else int(row.n_complete + row.n_failed))


TRIAL_FIELD_COLUMNS: dict[str, tuple[str, ...]] = {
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
    "error": ("error",),
    "attempts": ("attempts",),
    "worker": ("worker",),
    "completed_at": ("completed_at",),
    "elapsed_s": ("elapsed_s",),
    "cached_from": ("cached_from",),
    "evaluation_s": ("eval_wall_time_s",),
}
"""The columns each selectable field of a trial listing reads."""

TRIAL_SORT_KEYS: tuple[str, ...] = tuple(
    f"{sign}{c}" for c in ("number", *TRIAL_SORT_COLUMNS) for sign in ("", "-")
)
"""``sort=`` values of a trial listing: a column ascending, or with ``-`` descending."""


@dataclass(frozen=True)
class TrialFilter:
    """Which trials of a study a listing or an export holds (every given condition holds).

    Attributes:
        status: one trial status.
        aborted: True: only flights that ended early (an abort reason is stored); False: only
            trials without one.
        cost_min: cost >= this (trials without a cost never match a cost bound).
        cost_max: cost <= this.
        reason: case-insensitive text in the abort reason (one of ``hushtune.names.ABORT_NAMES``)
            or in a failed trial's error.
    """

    status: str | None = None
    aborted: bool | None = None
    cost_min: float | None = None
    cost_max: float | None = None
    reason: str | None = None

    def conditions(self, study_id: int) -> list[ColumnElement[bool]]:
        """The WHERE conditions (besides the study) of this filter on the trials of ``study_id``."""
        out: list[ColumnElement[bool]] = []
        if self.status is not None:
            out.append(status_in(self.status))
        if self.aborted is not None:
            out.append(Trial.abort_reason.is_not(None) if self.aborted else Trial.abort_reason.is_(None))
        if self.cost_min is not None:
            out.append(Trial.cost >= self.cost_min)
        if self.cost_max is not None:
            out.append(Trial.cost <= self.cost_max)
        if self.reason:
            named, error = self.reason_parts()
            if named is None:
                out.append(error)
            else:
                # NOTE: the error text is in no index; tested inline, it turns every sorted page
                # into a heap fetch per trial of the study (~90 ms at 100,000). As a set of numbers
                # (failed trials only, a handful) the page stays an index-only scan (~15 ms).
                failed = aliased(Trial)
                matching = select(failed.number).where(
                    failed.study_id == study_id,
                    failed.status.in_([literal_column(f"'{TrialStatus.FAILED}'")]),
                    func.lower(failed.error).contains(self.reason.lower(), autoescape=True),
                )
                out.append(or_(named, Trial.number.in_(matching)))
        return out

    def reason_parts(self) -> tuple[ColumnElement[bool] | None, ColumnElement[bool]]:
        """The ``reason`` condition as (abort reasons matching it, or None; failed trials' errors).

        Abort reasons are the kernel's fixed names, so the text picks names (an IN on the
        abort_reason index, not a scan); errors are free text, searched among failed trials.
        """
        needle = (self.reason or "").lower()
        names = [n for n in ABORT_NAMES if n is not None and needle in n.lower()]
        error = status_in(TrialStatus.FAILED) & func.lower(Trial.error).contains(needle, autoescape=True)
        return (Trial.abort_reason.in_(names) if names else None), error

    @property
    def only_status(self) -> bool:
        """Nothing but (at most) a status: the study's counters answer the count."""
        return self.aborted is None and self.cost_min is None and self.cost_max is None and not self.reason


def count_matching(session: Session, study_id: int, filters: TrialFilter) -> int | None:
    """Trials of a study that pass ``filters`` (None: no such study).

    A filter on the status alone is answered by the counters (``count_trials``); any other is
    counted on the indexes of migration 0004.
    """
    if filters.only_status:
        return count_trials(session, study_id, filters.status)
    if filters.aborted is False:
        # Not aborted = all minus aborted: two counts the indexes answer, where the direct count
        # would read every row (nearly all trials have no abort reason).
        everything = count_matching(session, study_id, replace(filters, aborted=None))
        if everything is None:
            return None
        return everything - int(count_matching(session, study_id, replace(filters, aborted=True)) or 0)
    if session.scalar(select(Study.id).where(Study.id == study_id)) is None:
        return None

    def count(*where: ColumnElement[bool]) -> int:
        return int(
            session.scalar(select(func.count()).select_from(Trial).where(Trial.study_id == study_id, *where))
            or 0
        )

    if not filters.reason:
        return count(*filters.conditions(study_id))
    # Reason matches = named abort reasons + failed errors not among them: two counts on indexes
    # (an OR of the two would read every row it matches to test the error text).
    rest = replace(filters, reason=None).conditions(study_id)
    named, error = filters.reason_parts()
    if named is None:
        return count(*rest, error)
    return count(*rest, named) + count(*rest, error, ~named | Trial.abort_reason.is_(None))


def _sort_parts(sort: str) -> tuple[Any, bool]:
    desc = sort.startswith("-")
    name = sort.lstrip("-")
    if name not in ("number", *TRIAL_SORT_COLUMNS):
        raise ValueError(f"sort: unknown trial sort {sort!r}")
    return getattr(Trial, name), desc


def page_numbers(
    session: Session,
    study_id: int,
    *,
    sort: str,
    filters: TrialFilter,
    limit: int,
    offset: int,
    total: int | None = None,
) -> list[int]:
    """The numbers of one sorted page of a study's trials, read from the sort column's index.

    Order: the column (ascending, or descending with ``-``), ties by number in the same direction;
    trials without a value (unfinished, or failed for a term) come last, by number. The two parts
    are two index range scans, so no query sorts the study (PostgreSQL cannot read a ``DESC NULLS
    LAST`` order backwards off an ascending index, and SQLite puts NULLs first).

    Args:
        total: the number of trials matching ``filters``, when the caller has counted them. A page
            in the back half is then read from the far end of the index (and reversed), so no page
            skips more than half the study's index entries: the deepest page of 100,000 trials
            costs what the middle one does.
    """
    col, desc = _sort_parts(sort)
    base = [Trial.study_id == study_id, *filters.conditions(study_id)]
    order = (col.desc(), Trial.number.desc()) if desc else (col.asc(), Trial.number.asc())
    nullable = col is not Trial.number and col is not Trial.status

    def numbers(where: Sequence[ColumnElement[bool]], by: Sequence[Any], lim: int, off: int) -> list[int]:
        if lim <= 0:
            return []
        stmt = select(Trial.number).where(*where).order_by(*by).limit(lim).offset(off)
        return [int(n) for n in session.scalars(stmt)]

    def count_where(cond: ColumnElement[bool]) -> int:
        return int(session.scalar(select(func.count()).select_from(Trial).where(*base, cond)) or 0)

    if total is not None and total >= offset > total // 2:
        # The same page counted from the end: the order reversed is (number descending) for the
        # trials without a value, then the valued ones in the opposite direction.
        n = min(limit, total - offset)
        back = total - offset - n
        reverse = (col.asc(), Trial.number.asc()) if desc else (col.desc(), Trial.number.desc())
        if not nullable:
            return numbers(base, reverse, n, back)[::-1]
        # Counting the few trials without a value reads only their index entries.
        n_none = count_where(col.is_(None))
        unvalued = numbers([*base, col.is_(None)], (Trial.number.desc(),), min(n, n_none - back), back)
        valued = numbers([*base, col.is_not(None)], reverse, n - len(unvalued), max(0, back - n_none))
        return (unvalued + valued)[::-1]
    if not nullable:
        return numbers(base, order, limit, offset)
    valued = numbers([*base, col.is_not(None)], order, limit, offset)
    if len(valued) == limit:
        return valued
    n_before = offset + len(valued) if valued else count_where(col.is_not(None))
    rest = numbers(
        [*base, col.is_(None)], (Trial.number.asc(),), limit - len(valued), max(0, offset - n_before)
    )
    return valued + rest


def list_trials(
    session: Session,
    study_id: int,
    *,
    fields: Sequence[str] = ("id", "number", "status", "cost"),
    sort: str = "number",
    filters: TrialFilter | None = None,
    limit: int = 100,
    offset: int = 0,
    total: int | None = None,
) -> list[ResultRow]:
    """A page of a study's trials holding only the columns ``fields`` need (and the number).

    The page's numbers come from the sort column's index (``page_numbers``), then its rows by
    ``(study_id, number)``: a "deferred join", so a deep page skips index entries, not rows.

    Args:
        fields: keys of ``TRIAL_FIELD_COLUMNS``.
        sort: one of ``TRIAL_SORT_KEYS``; trials without a value sort last.
        filters: which trials (default: all).
        total: how many trials match ``filters``, if counted (see ``page_numbers``).
    """
    nums = page_numbers(
        session,
        study_id,
        sort=sort,
        filters=filters or TrialFilter(),
        limit=limit,
        offset=offset,
        total=total,
    )
    if not nums:
        return []
    names = sorted({"number", *(c for f in fields for c in TRIAL_FIELD_COLUMNS[f])})
    cols = [getattr(Trial, c) for c in names]
    rows = session.execute(select(*cols).where(Trial.study_id == study_id, Trial.number.in_(nums))).all()
    at = {n: i for i, n in enumerate(nums)}
    return sorted(rows, key=lambda r: at[r.number])


def iter_trials(
    session: Session,
    study_id: int,
    *,
    fields: Sequence[str],
    sort: str = "number",
    filters: TrialFilter | None = None,
    chunk: int = 2000,
) -> Iterator[ResultRow]:
    """Every trial of a study that passes ``filters``, in ``sort`` order, ``chunk`` rows at a time.

    The same order as ``list_trials`` (valued rows, then those without a value by number), streamed
    from the database (a server-side cursor on PostgreSQL) in the caller's one transaction, so an
    export of 100,000 trials is one consistent snapshot and never held in memory whole.
    """
    col, desc = _sort_parts(sort)
    base = [Trial.study_id == study_id, *(filters or TrialFilter()).conditions(study_id)]
    names = sorted({"number", *(c for f in fields for c in TRIAL_FIELD_COLUMNS[f])})
    cols = [getattr(Trial, c) for c in names]
    order = (col.desc(), Trial.number.desc()) if desc else (col.asc(), Trial.number.asc())
    parts: list[tuple[list[ColumnElement[bool]], tuple[Any, ...]]] = [(base, order)]
    if col is not Trial.number and col is not Trial.status:
        parts = [([*base, col.is_not(None)], order), ([*base, col.is_(None)], (Trial.number.asc(),))]
    for where, by in parts:
        stmt = select(*cols).where(*where).order_by(*by).execution_options(yield_per=chunk)
        yield from session.execute(stmt)


# --- convergence --------------------------------------------------------------------------------


def convergence_head(session: Session, study_id: int) -> ResultRow | None:
    """The study columns a convergence curve needs: id, created_at, counters, active seconds."""
    return session.execute(
        select(Study.id, Study.created_at, Study.n_complete, Study.n_failed, Study.active_seconds).where(
            Study.id == study_id
        )
    ).one_or_none()


def finished_prefix(session: Session, study_id: int) -> tuple[int | None, int | None]:
    """``(first unfinished number, last finished number)`` of a study's trials (None: there is none)."""
    first_open = session.scalar(
        select(func.min(Trial.number)).where(
            Trial.study_id == study_id, status_in(TrialStatus.PENDING, TrialStatus.RUNNING)
        )
    )
    last_done = session.scalar(
        select(func.max(Trial.number)).where(
            Trial.study_id == study_id, status_in(TrialStatus.COMPLETE, TrialStatus.FAILED)
        )
    )
    return first_open, last_done


def improvements(session: Session, study_id: int, x: ConvergenceX, upto: int) -> list[Improvement]:
    """The complete trials numbered <= ``upto`` that beat every earlier one, in one window query.

    "Earlier" is by number (``x="evaluations"``) or by active seconds at completion
    (``"wall_time"``). The database keeps, per trial, the minimum cost of all earlier ones and
    returns only the rows that beat it, so a study of 100,000 trials sends back a few dozen rows.
    """
    order = (Trial.number,) if x == "evaluations" else (func.coalesce(Trial.elapsed_s, 0.0), Trial.number)
    prev_best = func.min(Trial.cost).over(order_by=order, rows=(None, -1)).label("prev_best")
    inner = (
        select(Trial.number, Trial.cost, Trial.elapsed_s, prev_best)
        .where(
            Trial.study_id == study_id,
            Trial.number <= upto,
            status_in(TrialStatus.COMPLETE),
            Trial.cost.is_not(None),
        )
        .subquery()
    )
    stmt = select(inner.c.number, inner.c.cost, inner.c.elapsed_s).where(
        (inner.c.prev_best.is_(None)) | (inner.c.cost < inner.c.prev_best)
    )
    return [(int(r.number), float(r.cost), r.elapsed_s) for r in session.execute(stmt)]


def complete_costs(session: Session, study_id: int, lo: int, hi: int | None) -> list[Improvement]:
    """``(number, cost, elapsed_s)`` of the complete trials numbered in ``(lo, hi]`` (hi None: no bound)."""
    where = [
        Trial.study_id == study_id,
        Trial.number > lo,
        status_in(TrialStatus.COMPLETE),
        Trial.cost.is_not(None),
    ]
    if hi is not None:
        where.append(Trial.number <= hi)
    stmt = select(Trial.number, Trial.cost, Trial.elapsed_s).where(*where)
    return [(int(r.number), float(r.cost), r.elapsed_s) for r in session.execute(stmt)]


def trial_costs(session: Session, study_id: int, points: int) -> tuple[int, list[CostRow]]:
    """Every complete trial's ``(number, cost, elapsed_s, abort_reason)``, or at most ``points`` of them.

    When a study has more complete trials than ``points``, the trials are cut into ``points // 2``
    runs of consecutive numbers and each run keeps its cheapest and its most expensive trial (one
    ``GROUP BY`` in the database): the scatter keeps its envelope and its outliers, and a study of
    100,000 trials sends a few thousand rows. Returns the number of complete trials and the rows,
    by number.
    """
    where = [Trial.study_id == study_id, status_in(TrialStatus.COMPLETE), Trial.cost.is_not(None)]
    cols = (Trial.number, Trial.cost, Trial.elapsed_s, Trial.abort_reason)
    count = int(session.scalar(select(func.count()).select_from(Trial).where(*where)) or 0)
    if count <= points:
        stmt = select(*cols).where(*where).order_by(Trial.number)
        return count, [_cost_row(r) for r in session.execute(stmt)]
    top = int(session.scalar(select(func.max(Trial.number)).where(*where)) or 0)
    width = max(1, -(-(top + 1) // max(1, points // 2)))  # ceil: numbers per run
    run = Trial.number // width
    ranked = (
        select(
            Trial.number,
            Trial.cost,
            Trial.elapsed_s,
            Trial.abort_reason,
            func.row_number().over(partition_by=run, order_by=(Trial.cost.asc(), Trial.number)).label("lo"),
            func.row_number().over(partition_by=run, order_by=(Trial.cost.desc(), Trial.number)).label("hi"),
        )
        .where(*where)
        .subquery()
    )
    stmt = (
        select(ranked.c.number, ranked.c.cost, ranked.c.elapsed_s, ranked.c.abort_reason)
        .where((ranked.c.lo == 1) | (ranked.c.hi == 1))
        .order_by(ranked.c.number)
    )
    return count, [_cost_row(r) for r in session.execute(stmt)]


def complete_gains(session: Session, study_id: int, every: int = 1) -> list[tuple[float, list[float]]]:
    """``(cost, gains)`` of the complete trials whose number is a multiple of ``every``."""
    where = [Trial.study_id == study_id, status_in(TrialStatus.COMPLETE), Trial.cost.is_not(None)]
    if every > 1:
        where.append(Trial.number % every == 0)
    stmt = select(Trial.cost, Trial.gains).where(*where).order_by(Trial.number)
    return [(float(r.cost), list(r.gains)) for r in session.execute(stmt)]


def _cost_row(r: ResultRow) -> CostRow:
    return (int(r.number), float(r.cost), r.elapsed_s, r.abort_reason)


# --- controllers and missions -------------------------------------------------------------------


def get_controller(session: Session, controller_id: int) -> Controller | None:
    """One controller by id."""
    return session.get(Controller, controller_id)


def controller_named(session: Session, name: str) -> Controller | None:
    """The controller with this (unique) name."""
    return session.scalar(select(Controller).where(Controller.name == name))


def find_controller(session: Session, ref: int | str) -> Controller | None:
    """A controller by id (an int) or by name (a str); an id out of the column's range names none."""
    if isinstance(ref, int):
        return get_controller(session, ref) if 1 <= ref <= MAX_ROW_ID else None
    return controller_named(session, ref)


def ziegler_nichols_controller(session: Session) -> Controller | None:
    """The stored automated Ziegler-Nichols controller (``hushtune baseline ziegler-nichols --save``)."""
    return controller_named(session, ZIEGLER_NICHOLS_CONTROLLER)


def list_controllers(
    session: Session, *, source: str | None = None, limit: int = 50, offset: int = 0
) -> tuple[list[Controller], int]:
    """Controllers, oldest first, optionally of one source, and their total."""
    where = [Controller.source == source] if source else []
    count = session.scalar(select(func.count()).select_from(Controller).where(*where)) or 0
    rows = session.scalars(
        select(Controller).where(*where).order_by(Controller.id).limit(limit).offset(offset)
    )
    return list(rows), int(count)


def study_using_controller(session: Session, controller_id: int) -> int | None:
    """The id of a study whose best controller this is, if any."""
    return session.scalar(select(Study.id).where(Study.best_controller_id == controller_id).limit(1))


def running_evaluation_of(session: Session, controller_id: int) -> int | None:
    """The id of a running evaluation of this controller, if any."""
    return session.scalar(
        select(ControllerEvaluation.id)
        .where(
            ControllerEvaluation.controller_id == controller_id,
            ControllerEvaluation.status == EvaluationStatus.RUNNING,
        )
        .limit(1)
    )


def list_missions(session: Session, *, limit: int = 50, offset: int = 0) -> tuple[list[Mission], int]:
    """Stored missions, oldest (the packaged ones) first, and their total."""
    count = session.scalar(select(func.count()).select_from(Mission)) or 0
    rows = session.scalars(select(Mission).order_by(Mission.id).limit(limit).offset(offset))
    return list(rows), int(count)


def mission_named(session: Session, name: str) -> Mission | None:
    """The mission with this (unique) name."""
    return session.scalar(select(Mission).where(Mission.name == name))


def as_row_id(ref: str) -> int | None:
    """``ref`` as a row id when it is ASCII digits within the column's range, else None."""
    if ref.isascii() and ref.isdigit() and len(ref) <= 10 and 1 <= int(ref) <= MAX_ROW_ID:
        return int(ref)
    return None


def find_mission(session: Session, ref: str) -> Mission | None:
    """A mission by id (a string of digits) or by name.

    New missions cannot have all-digit names (``services.catalog.create_mission``); one stored
    before that rule is still found by name when no mission has that id.
    """
    row_id = as_row_id(ref)
    if row_id is not None:
        row = session.get(Mission, row_id)
        if row is not None:
            return row
    return mission_named(session, ref)


# --- campaigns ----------------------------------------------------------------------------------


def get_campaign(session: Session, campaign_id: int) -> Campaign | None:
    """One campaign by id."""
    return session.get(Campaign, campaign_id)


def list_campaigns(session: Session, *, limit: int = 50, offset: int = 0) -> tuple[list[Campaign], int]:
    """Campaigns, newest first, and their total."""
    count = session.scalar(select(func.count()).select_from(Campaign)) or 0
    rows = session.scalars(select(Campaign).order_by(Campaign.id.desc()).limit(limit).offset(offset))
    return list(rows), int(count)


def campaign_statuses(session: Session, campaign_id: int) -> list[ResultRow]:
    """``(id, status)`` of a campaign's studies, in creation order."""
    stmt = select(Study.id, Study.status).where(Study.campaign_id == campaign_id).order_by(Study.id)
    return list(session.execute(stmt).all())


def campaign_studies(session: Session, campaign_id: int) -> list[Study]:
    """A campaign's studies, in creation order."""
    return list(session.scalars(select(Study).where(Study.campaign_id == campaign_id).order_by(Study.id)))


# --- API keys -----------------------------------------------------------------------------------


def keys_with_prefix(session: Session, prefix: str) -> list[ResultRow]:
    """``(id, name, key_hash, scopes, revoked_at)`` of the keys with this public prefix."""
    stmt = select(ApiKey.id, ApiKey.name, ApiKey.key_hash, ApiKey.scopes, ApiKey.revoked_at).where(
        ApiKey.prefix == prefix
    )
    return list(session.execute(stmt).all())


def find_keys(session: Session, ref: str) -> list[ApiKey]:
    """Keys by id (digits), else by prefix, else the active keys with that name."""
    row_id = as_row_id(ref)
    if row_id is not None:
        row = session.get(ApiKey, row_id)
        if row is not None:
            return [row]
    rows = list(session.scalars(select(ApiKey).where(ApiKey.prefix == ref)))
    if rows:
        return rows
    return list(session.scalars(select(ApiKey).where(ApiKey.name == ref, ApiKey.revoked_at.is_(None))))


def list_keys(session: Session) -> list[ApiKey]:
    """Every key, oldest first (rows hold the hash, never the key)."""
    return list(session.scalars(select(ApiKey).order_by(ApiKey.id)))


# --- service metrics ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ServiceCounts:
    """What ``/metrics`` reports, read without scanning trials.

    Attributes:
        studies: studies per status.
        trials_complete, trials_failed: sums of the per-study counters.
        evaluations_per_s: evaluations per active second, summed over running studies.
        queue_depth: unfinished trials of running studies (``(study_id, status)`` index).
        evaluations: controller evaluations per status.
    """

    studies: dict[str, int]
    trials_complete: int
    trials_failed: int
    evaluations_per_s: float
    queue_depth: int
    evaluations: dict[str, int]


def service_counts(session: Session) -> ServiceCounts:
    """The numbers of ``/metrics``, in one transaction."""
    by_status = {
        s: int(n) for s, n in session.execute(select(Study.status, func.count()).group_by(Study.status))
    }
    complete, failed = session.execute(
        select(func.coalesce(func.sum(Study.n_complete), 0), func.coalesce(func.sum(Study.n_failed), 0))
    ).one()
    running = session.execute(
        select(Study.id, Study.n_complete, Study.n_failed, Study.active_seconds).where(
            Study.status == StudyStatus.RUNNING
        )
    ).all()
    rate = sum((r.n_complete + r.n_failed) / r.active_seconds for r in running if (r.active_seconds or 0) > 0)
    queued: int | None = 0
    if running:
        queued = session.scalar(
            select(func.count())
            .select_from(Trial)
            .where(
                Trial.study_id.in_([r.id for r in running]),
                status_in(TrialStatus.PENDING, TrialStatus.RUNNING),
            )
        )
    evals = {
        s: int(n)
        for s, n in session.execute(
            select(ControllerEvaluation.status, func.count()).group_by(ControllerEvaluation.status)
        )
    }
    return ServiceCounts(
        studies=by_status,
        trials_complete=int(complete),
        trials_failed=int(failed),
        evaluations_per_s=float(rate),
        queue_depth=int(queued or 0),
        evaluations=evals,
    )
