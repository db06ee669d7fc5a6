"""Best-so-far curves of stored studies: cost against evaluations or active wall time.

A convergence curve is a step function: the best cost stays flat between improvements. The
database returns only the improvements (a window query, ``services.store.queries.improvements``),
so the curve is exact with few points; when there are more improvements than the client asked for,
:func:`downsample_steps` keeps the first and the last and spreads the rest evenly over x, so the
shape (early fast descent, late plateaus) is kept and the final best is always present.

An in-process cache of each study's finished prefix (:class:`_CurveCache`) makes a dashboard
polling a study of 100,000 trials cost a few index lookups per request. The one definition of a
study's convergence, shared by the API and any report.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from services.store import queries
from services.store.queries import ConvergenceX, Improvement
from services.studies.service import StudyNotFound


@dataclass(frozen=True)
class Step:
    """One point of a best-so-far curve: at `x`, the best cost became `best_cost` (trial `trial_number`)."""

    x: float
    best_cost: float
    trial_number: int


@dataclass(frozen=True)
class Convergence:
    """A study's downsampled curve.

    Attributes:
        x: what the curve is against (``evaluations``: trial number + 1; ``wall_time``: active s).
            Both have the same improvements (by trial number): against wall time each sits at the
            active second its trial finished, non-decreasing, so the two views tell one story.
        evaluations_done: finished trials (complete + failed).
        improvements: strict improvements before downsampling.
        steps: the kept points; each a real improvement, except an optional final point at the
            last evaluation (or the active seconds so far) carrying the final best.
    """

    study_id: int
    x: ConvergenceX
    evaluations_done: int
    improvements: int
    steps: list[Step]


def best_so_far(xs: Sequence[float], costs: Sequence[float], numbers: Sequence[int]) -> list[Step]:
    """The improvements of a sequence of costs, in the given order.

    Args:
        xs: x of each trial (evaluation count or seconds), non-decreasing.
        costs: cost of each trial; non-finite costs never count as improvements.
        numbers: trial numbers.

    Returns:
        One :class:`Step` per strict improvement.

    Raises:
        ValueError: the three sequences differ in length.
    """
    if not (len(xs) == len(costs) == len(numbers)):
        raise ValueError("xs, costs, numbers: must have the same length")
    out: list[Step] = []
    best = math.inf
    for x, c, n in zip(xs, costs, numbers, strict=True):
        if c is not None and math.isfinite(c) and c < best:
            best = c
            out.append(Step(float(x), float(c), int(n)))
    return out


def downsample_steps(steps: Sequence[Step], points: int, x_end: float | None = None) -> list[Step]:
    """Reduce a step curve to at most `points` points, keeping its first and last improvement.

    Args:
        steps: improvements in increasing x.
        points: maximum number of points to return (>= 2).
        x_end: x of the last evaluation; when beyond the last improvement, a final point at
            `x_end` with the final best is appended (so the curve reaches the current budget).

    Returns:
        The kept steps; each is a real improvement, except the optional final point.

    Raises:
        ValueError: ``points`` below 2.
    """
    if points < 2:
        raise ValueError("points: must be at least 2")
    tail = []
    if steps and x_end is not None and x_end > steps[-1].x:
        last = steps[-1]
        tail = [Step(float(x_end), last.best_cost, last.trial_number)]
        points -= 1
    if len(steps) <= points:
        return list(steps) + tail
    if points == 1:
        return [steps[-1], *tail]
    # Pick, for each of `points` evenly spaced x targets, the last improvement at or before it.
    x0, x1 = steps[0].x, steps[-1].x
    kept: list[Step] = []
    j = 0
    for k in range(points):
        target = x0 + (x1 - x0) * k / (points - 1)
        while j + 1 < len(steps) and steps[j + 1].x <= target:
            j += 1
        if not kept or kept[-1] is not steps[j]:
            kept.append(steps[j])
    if kept[-1] is not steps[-1]:
        kept.append(steps[-1])
    return kept + tail


def _order_key(x: ConvergenceX) -> Callable[[Improvement], tuple[float, ...]]:
    if x == "evaluations":
        return lambda r: (r[0],)
    return lambda r: (r[2] if r[2] is not None else 0.0, r[0])


def _strict_improvements(rows: list[Improvement], x: ConvergenceX) -> list[Improvement]:
    out: list[Improvement] = []
    best: float | None = None
    for r in sorted(rows, key=_order_key(x)):
        if best is None or r[1] < best:
            best = r[1]
            out.append(r)
    return out


_CacheKey = tuple[int, Any, str]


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
        self._data: OrderedDict[_CacheKey, tuple[int, list[Improvement]]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: _CacheKey) -> tuple[int, list[Improvement]] | None:
        with self._lock:
            value = self._data.get(key)
            if value is not None:
                self._data.move_to_end(key)
            return value

    def put(self, key: _CacheKey, watermark: int, steps: list[Improvement]) -> None:
        with self._lock:
            old = self._data.get(key)
            if old is None or old[0] <= watermark:
                self._data[key] = (watermark, steps)
                self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)


_CURVES = _CurveCache()


def _all_improvements(session: Session, study: Any, x: ConvergenceX) -> tuple[list[Improvement], int | None]:
    """All improvements of a study's complete trials in `x` order, and the last finished number."""
    first_open, last_done = queries.finished_prefix(session, study.id)
    if last_done is None:
        return [], None
    watermark = (first_open - 1) if first_open is not None else last_done
    key = (study.id, study.created_at, x)
    cached = _CURVES.get(key)
    if cached is None:
        prefix = queries.improvements(session, study.id, x, watermark) if watermark >= 0 else []
    elif cached[0] < watermark:
        newer = queries.complete_costs(session, study.id, cached[0], watermark)
        prefix = _strict_improvements(cached[1] + newer, x)
    else:
        watermark, prefix = cached
    _CURVES.put(key, watermark, prefix)
    tail = queries.complete_costs(session, study.id, watermark, None)
    rows = _strict_improvements(prefix + tail, x) if tail else prefix
    return rows, last_done


def convergence(
    session: Session, study_id: int, x: ConvergenceX = "evaluations", points: int = 200
) -> Convergence:
    """Best-so-far cost against evaluations (trial number + 1) or active seconds, downsampled.

    Args:
        session: an open (read) session.
        study_id: the study.
        x: ``evaluations`` or ``wall_time``.
        points: at most this many points (>= 2).

    Raises:
        StudyNotFound: no such study.
        ValueError: ``points`` below 2.
    """
    study = queries.convergence_head(session, study_id)
    if study is None:
        raise StudyNotFound(f"study {study_id} not found")
    # Both views show the same improvements (those in evaluation order), so their counts and
    # steps agree; against wall time each sits at the active second its trial finished, kept
    # non-decreasing (a trial finishing before an earlier-numbered one is placed with it).
    rows, last_done = _all_improvements(session, study, "evaluations")
    if x == "evaluations":
        steps = [Step(n + 1.0, c, n) for n, c, _ in rows]
        x_end = float(last_done) + 1.0 if rows and last_done is not None else None
    else:
        steps, at = [], 0.0
        for n, c, e in rows:
            at = max(at, float(e or 0.0))
            steps.append(Step(at, c, n))
        x_end = float(study.active_seconds or 0.0) if rows else None
    return Convergence(
        study_id=study_id,
        x=x,
        evaluations_done=int(study.n_complete + study.n_failed),
        improvements=len(steps),
        steps=downsample_steps(steps, points, x_end=x_end),
    )


@dataclass(frozen=True)
class TrialCosts:
    """Each complete trial's (number, cost, active s, abort reason), or each run's extremes."""

    count: int
    rows: list[queries.CostRow]


_COSTS: OrderedDict[tuple[int, Any, int, int], TrialCosts] = OrderedDict()
_COSTS_LOCK = threading.Lock()


def trial_costs(session: Session, study_id: int, points: int = 4000) -> TrialCosts:
    """The convergence scatter of a study (``queries.trial_costs``), cached while nothing finishes.

    Complete trials are final, so the answer depends only on how many there are: it is kept per
    (study, created_at, complete trials, points), and a finished study of 100,000 trials is
    scanned once, not on every page load.

    Raises:
        StudyNotFound: no such study.
    """
    study = queries.convergence_head(session, study_id)
    if study is None:
        raise StudyNotFound(f"study {study_id} not found")
    key = (study.id, study.created_at, int(study.n_complete), points)
    with _COSTS_LOCK:
        hit = _COSTS.get(key)
        if hit is not None:
            _COSTS.move_to_end(key)
            return hit
    count, rows = queries.trial_costs(session, study_id, points)
    value = TrialCosts(count, rows)
    with _COSTS_LOCK:
        _COSTS[key] = value
        while len(_COSTS) > 64:  # a few thousand rows each
            _COSTS.popitem(last=False)
    return value
