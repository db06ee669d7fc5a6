"""Rows of the store -> public schemas (no queries here)."""

from __future__ import annotations

from typing import Any

from api.gains import to_named
from api.schemas.controllers import ControllerPublic
from api.schemas.missions import MissionPublic
from api.schemas.studies import StudyLinks, StudyProgress, StudyPublic, StudySummary
from api.schemas.trials import TrialPublic, TrialTimings
from services.store.models import METRIC_NAMES, TERM_NAMES, Controller, Mission, Study, Trial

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


def progress(study: Study, best_trial_number: int | None = None) -> StudyProgress:
    """Budget used, rate and ETA of a study.

    The rate is evaluations per active second (time the study was actually driven, so pauses do not
    dilute it); the ETA is the active time left to the nearest budget at that rate.
    """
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
    final = study.status in ("completed", "failed", "cancelled")
    return StudyProgress(
        evaluations_done=done,
        evaluations_complete=study.n_complete,
        evaluations_failed=study.n_failed,
        max_evaluations=study.max_evaluations,
        active_seconds=active,
        max_active_seconds=study.max_active_seconds,
        target_cost=study.target_cost,
        fraction=(1.0 if final and study.status == "completed" else max(fractions)) if fractions else None,
        evaluations_per_s=rate,
        eta_seconds=0.0 if final else (min(etas) if etas else None),
        best_cost=study.best_cost,
        best_trial_id=study.best_trial_id,
        best_trial_number=best_trial_number,
    )


def study_public(study: Study, best_trial_number: int | None = None) -> StudyPublic:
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


def terms_of(row: Any) -> dict[str, float | None]:
    return {t: getattr(row, t) for t in TERM_NAMES}


def indicators_of(row: Any) -> dict[str, float | int | None]:
    return {m: getattr(row, m) for m in METRIC_NAMES}


def trial_public(trial: Trial) -> TrialPublic:
    return TrialPublic(
        id=trial.id,
        study_id=trial.study_id,
        number=trial.number,
        generation=trial.generation,
        status=trial.status,
        seed=trial.seed,
        gains=to_named(trial.gains),
        cost=trial.cost,
        terms=terms_of(trial),
        raw_terms=trial.raw_terms,
        indicators=indicators_of(trial),
        abort_reason=trial.abort_reason,
        error=trial.error,
        attempts=trial.attempts,
        worker=trial.worker,
        timings=TrialTimings(
            created_at=trial.created_at,
            dispatched_at=trial.dispatched_at,
            completed_at=trial.completed_at,
            deadline_at=trial.deadline_at,
            evaluation_s=trial.eval_wall_time_s,
            elapsed_s=trial.elapsed_s,
        ),
    )


def controller_public(c: Controller) -> ControllerPublic:
    return ControllerPublic(
        id=c.id,
        name=c.name,
        description=c.description or "",
        source=c.source,
        gains=to_named(c.gains),
        study_id=c.study_id,
        trial_id=c.trial_id,
        cost=c.cost,
        owner_key_id=c.owner_key_id,
        created_at=c.created_at,
    )


def mission_public(m: Mission) -> MissionPublic:
    return MissionPublic(
        id=m.id,
        name=m.name,
        description=m.description or "",
        waypoints=m.waypoints,
        builtin=bool(m.builtin),
        owner_key_id=m.owner_key_id,
        created_at=m.created_at,
    )
