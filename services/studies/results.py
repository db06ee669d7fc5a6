"""What a study has produced: its progress, and its best trial against its baseline.

The one definition of "best against baseline", used by ``hushtune tune``, ``GET
/studies/{id}/best``, the dashboard and any report, so they always print the same numbers:

- the best trial is ``services.store.queries.best_trial`` (lowest cost, ties by number);
- the baseline is ``studies.baseline``, written ONCE by the scheduler when the study first runs:
  the warm start (the manual gains when there is none) flown on the study's own scenario with the
  seed trial 0 gets (``source``, ``gains``, ``seed``, and ``evaluation`` = ``Evaluation.to_dict()``
  or ``error`` when that flight could not be evaluated). It never changes afterwards, whatever the
  seeding, so it is the same at the first trial and at the end.

Reading never simulates: a study that has no stored baseline yet (queued, or made before the
column existed) reports it as not evaluated (:data:`BASELINE_PENDING`), with every baseline
value ``None``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from sqlalchemy.orm import Session

from hushtune.errors import ConflictError
from hushtune.names import FINAL_STUDY_STATUSES, METRIC_NAMES, TERM_NAMES, StudyStatus
from services.store import queries
from services.studies.service import StudyNotFound

BASELINE_PENDING = "baseline not evaluated yet"
"""What reports say instead of numbers while a study has no stored baseline."""

BaselineStatus = Literal["evaluated", "failed", "not_evaluated"]


class NoCompletedTrial(ConflictError):
    """The study has no completed trial yet, so it has no best (HTTP 409)."""


@dataclass(frozen=True)
class Progress:
    """How far a study is, from its row alone (no trial scan).

    Attributes:
        simulations: finished trials that were simulated: the evaluations minus the hits of
            the evaluation cache (``services.studies.cache``), which count toward the budget
            but cost no simulation.
        evaluations_per_s: finished trials per active second (time the study was actually
            driven, so pauses do not dilute it); None before the first one.
        fraction: share of the budget used, 0..1 (the larger of evaluations and time; 1 once
            completed); None without an evaluation or time budget.
        eta_seconds: active seconds to the nearest budget at the current rate (0 when final).
    """

    evaluations_done: int
    evaluations_complete: int
    evaluations_failed: int
    simulations: int
    max_evaluations: int | None
    active_seconds: float
    max_active_seconds: float | None
    target_cost: float | None
    fraction: float | None
    evaluations_per_s: float | None
    eta_seconds: float | None
    best_cost: float | None
    best_trial_id: int | None


def study_progress(study: Any) -> Progress:
    """The progress of a study row (an ORM ``Study`` or a listing row with the same columns)."""
    done = study.n_complete + study.n_failed
    active = float(study.active_seconds or 0.0)
    rate = done / active if active > 0 and done > 0 else None
    fractions, etas = [], []
    if study.max_evaluations:
        fractions.append(min(1.0, done / study.max_evaluations))
        if rate:
            etas.append(max(0.0, (study.max_evaluations - done) / rate))
    if study.max_active_seconds:
        fractions.append(min(1.0, active / study.max_active_seconds))
        etas.append(max(0.0, study.max_active_seconds - active))
    final = study.status in FINAL_STUDY_STATUSES
    fraction = None
    if fractions:
        fraction = 1.0 if study.status == StudyStatus.COMPLETED else max(fractions)
    return Progress(
        evaluations_done=done,
        evaluations_complete=study.n_complete,
        evaluations_failed=study.n_failed,
        simulations=done - int(study.n_cached or 0),
        max_evaluations=study.max_evaluations,
        active_seconds=active,
        max_active_seconds=study.max_active_seconds,
        target_cost=study.target_cost,
        fraction=fraction,
        evaluations_per_s=rate,
        eta_seconds=0.0 if final else (min(etas) if etas else None),
        best_cost=study.best_cost,
        best_trial_id=study.best_trial_id,
    )


@dataclass(frozen=True)
class Baseline:
    """A study's stored baseline (``studies.baseline``).

    Attributes:
        source: ``warm_start`` (the study's warm start) or ``manual`` (it had none).
        gains: the 15 gains flown.
        seed: the simulator seed (trial 0's).
        evaluation: ``Evaluation.to_dict()`` of the flight, or None when it failed.
        error: why it could not be evaluated, or None.
    """

    source: str
    gains: list[float]
    seed: int
    evaluation: dict[str, Any] | None
    error: str | None

    @property
    def status(self) -> BaselineStatus:
        return "evaluated" if self.evaluation is not None else "failed"

    @property
    def cost(self) -> float | None:
        return _num(self.evaluation["cost"]) if self.evaluation is not None else None

    def term(self, name: str) -> float | None:
        return _num((self.evaluation or {}).get("terms", {}).get(name))

    def metric(self, name: str) -> float | None:
        return _num((self.evaluation or {}).get("metrics", {}).get(name))


def stored_baseline(study: Any) -> Baseline | None:
    """The baseline stored with a study, or None when the scheduler has not evaluated it yet."""
    data = study.baseline
    if not data:
        return None
    return Baseline(
        source=str(data["source"]),
        gains=[float(g) for g in data["gains"]],
        seed=int(data["seed"]),
        evaluation=data.get("evaluation"),
        error=data.get("error"),
    )


@dataclass(frozen=True)
class Comparison:
    """One cost term or metric of the best trial beside the baseline (paper Table 6)."""

    term: str
    best: float | None
    baseline: float | None
    change_pct: float | None
    """``100 (best - baseline) / |baseline|``; None when the baseline is missing, 0 or not finite."""


@dataclass(frozen=True)
class BestAgainstBaseline:
    """A study's best trial and its decomposition against the stored baseline.

    ``terms`` lists the Eq. 17 terms then ``total`` (the cost); ``metrics`` the summary metrics.
    ``baseline`` is None until the scheduler has evaluated it (``baseline_note`` says so).
    """

    study_id: int
    trial_id: int
    trial_number: int
    cost: float
    gains: list[float]
    controller_id: int | None
    baseline: Baseline | None
    terms: list[Comparison]
    metrics: list[Comparison]

    @property
    def baseline_status(self) -> BaselineStatus:
        return "not_evaluated" if self.baseline is None else self.baseline.status

    @property
    def baseline_note(self) -> str | None:
        """Why the baseline columns are empty, for a person (None when it was evaluated)."""
        if self.baseline is None:
            return BASELINE_PENDING
        if self.baseline.error is not None:
            return f"baseline evaluation failed: {self.baseline.error}"
        return None


def _pct(best: float | None, base: float | None) -> float | None:
    if best is None or base is None or base == 0 or not math.isfinite(base):
        return None
    return 100.0 * (best - base) / abs(base)


def _num(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def best_against_baseline(session: Session, study_id: int) -> BestAgainstBaseline:
    """The best trial of a study and its cost decomposition against the stored baseline.

    Raises:
        StudyNotFound: no such study.
        NoCompletedTrial: the study has no completed trial yet.
    """
    study = queries.get_study(session, study_id)
    if study is None:
        raise StudyNotFound(f"study {study_id} not found")
    best = queries.best_trial(session, study_id)
    if best is None or best.cost is None:
        raise NoCompletedTrial(f"study {study_id} has no completed trial yet")
    base = stored_baseline(study)

    def compare(name: str, value: float | None, reference: float | None) -> Comparison:
        return Comparison(name, value, reference, _pct(value, reference))

    terms = [compare(k, _num(getattr(best, k)), base.term(k) if base else None) for k in TERM_NAMES]
    terms.append(compare("total", float(best.cost), base.cost if base else None))
    metrics = [compare(k, _num(getattr(best, k)), base.metric(k) if base else None) for k in METRIC_NAMES]
    return BestAgainstBaseline(
        study_id=study_id,
        trial_id=best.id,
        trial_number=best.number,
        cost=float(best.cost),
        gains=[float(g) for g in best.gains],
        controller_id=study.best_controller_id,
        baseline=base,
        terms=terms,
        metrics=metrics,
    )
