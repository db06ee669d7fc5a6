"""Studies, their progress, best against baseline and convergence -> public schemas."""

from __future__ import annotations

from typing import Any

from api.schemas.studies import (
    BestPublic,
    ConvergencePoint,
    ConvergencePublic,
    HypervolumePoint,
    ParetoObjective,
    ParetoPoint,
    ParetoPublic,
    StudyLinks,
    StudyProgress,
    StudyPublic,
    StudySummary,
    TermComparison,
)
from services.gains import named as to_named
from services.studies.convergence import Convergence
from services.studies.pareto import Front, FrontPoint
from services.studies.results import BestAgainstBaseline, Comparison, study_progress

API = "/api/v1"


def study_links(study_id: int) -> StudyLinks:
    base = f"{API}/studies/{study_id}"
    return StudyLinks(
        self=base,
        trials=f"{base}/trials",
        convergence=f"{base}/convergence",
        best=f"{base}/best",
        events=f"{base}/events",
    )


def progress(study: Any, best_trial_number: int | None = None) -> StudyProgress:
    """Budget used, rate and ETA of a study (``services.studies.results.study_progress``)."""
    p = study_progress(study)
    return StudyProgress(
        evaluations_done=p.evaluations_done,
        evaluations_complete=p.evaluations_complete,
        evaluations_failed=p.evaluations_failed,
        simulations=p.simulations,
        max_evaluations=p.max_evaluations,
        active_seconds=p.active_seconds,
        max_active_seconds=p.max_active_seconds,
        target_cost=p.target_cost,
        fraction=p.fraction,
        evaluations_per_s=p.evaluations_per_s,
        eta_seconds=p.eta_seconds,
        best_cost=p.best_cost,
        best_trial_id=p.best_trial_id,
        best_trial_number=best_trial_number,
    )


def study_public(study: Any, best_trial_number: int | None = None) -> StudyPublic:
    return StudyPublic(
        id=study.id,
        name=study.name,
        algorithm=study.algorithm,
        status=study.status,
        stop_reason=study.stop_reason,
        error=study.error,
        owner_key_id=study.owner_key_id,
        campaign_id=study.campaign_id,
        best_controller_id=study.best_controller_id,
        seed=study.seed,
        batch_size=study.batch_size,
        created_at=study.created_at,
        started_at=study.started_at,
        updated_at=study.updated_at,
        finished_at=study.finished_at,
        progress=progress(study, best_trial_number),
        spec=study.spec,
        note=study.note or "",
        links=study_links(study.id),
    )


def study_summary(study: Any) -> StudySummary:
    return StudySummary(
        id=study.id,
        name=study.name,
        algorithm=study.algorithm,
        status=study.status,
        owner_key_id=study.owner_key_id,
        campaign_id=study.campaign_id,
        created_at=study.created_at,
        progress=progress(study),
        links=study_links(study.id),
    )


def _comparison(c: Comparison) -> TermComparison:
    return TermComparison(term=c.term, best=c.best, baseline=c.baseline, change_pct=c.change_pct)


def best_public(result: BestAgainstBaseline) -> BestPublic:
    base = result.baseline
    return BestPublic(
        study_id=result.study_id,
        trial_id=result.trial_id,
        trial_number=result.trial_number,
        cost=result.cost,
        gains=to_named(result.gains),
        controller_id=result.controller_id,
        baseline=base.source if base is not None else None,  # type: ignore[arg-type]
        baseline_gains=to_named(base.gains) if base is not None else None,
        baseline_seed=base.seed if base is not None else None,
        baseline_cost=base.cost if base is not None else None,
        baseline_status=result.baseline_status,
        baseline_note=result.baseline_note,
        terms=[_comparison(c) for c in result.terms],
        metrics=[_comparison(c) for c in result.metrics],
    )


def convergence_public(curve: Convergence) -> ConvergencePublic:
    return ConvergencePublic(
        study_id=curve.study_id,
        x=curve.x,
        x_unit="evaluations" if curve.x == "evaluations" else "s",
        evaluations_done=curve.evaluations_done,
        improvements=curve.improvements,
        points=[
            ConvergencePoint(x=s.x, best_cost=s.best_cost, trial_number=s.trial_number) for s in curve.steps
        ],
    )


def _pareto_point(p: FrontPoint) -> ParetoPoint:
    return ParetoPoint(
        trial_number=p.number,
        trial_id=p.trial_id,
        gains=to_named(p.gains),
        objectives=p.objectives,
        cost=p.cost,
        terms=p.terms,
        metrics=p.metrics,
        knee=p.knee,
    )


def pareto_public(front: Front) -> ParetoPublic:
    end = front.offset + len(front.points)
    return ParetoPublic(
        study_id=front.study_id,
        objectives=[ParetoObjective(**o) for o in front.objectives],
        count=front.count,
        offset=front.offset,
        next_offset=end if end < front.count else None,
        points=[_pareto_point(p) for p in front.points],
        knee=None if front.knee is None else _pareto_point(front.knee),
        knee_trial_number=front.knee_number,
        hypervolume=front.hypervolume,
        reference_point=front.reference_point,
        evaluations_told=front.evaluations_told,
        history=[HypervolumePoint(evaluations=int(n), hypervolume=hv) for n, hv in front.history],
    )
