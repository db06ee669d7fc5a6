"""Study service functions: create a study, pause, resume, cancel, delete.

These are the write paths the CLI and the REST API share. Each takes an open
session (the caller's unit of work, ``Store.transaction(write=True)``) and
raises ``StudyError`` subclasses for outcomes the caller maps to 404/409.

Transitions: ``queued -> running`` (a scheduler took it), ``running|queued ->
paused`` (pause), ``paused -> queued`` (resume), any non-final -> ``cancelled``,
``running -> completed|failed`` (the scheduler). Final states stay final.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from services.store.models import FINAL_STUDY_STATUSES, FINAL_TRIAL_STATUSES, Study, Trial, utcnow
from services.studies.records import fail_trial, store_best_controller
from services.studies.resolve import build_scenario, resolve_warm_start, scenario_key
from services.studies.spec import StudySpec, parse_spec


class StudyError(Exception):
    """Root of the study service's errors."""


class StudyNotFound(StudyError):
    """No study with that id (HTTP 404)."""


class InvalidTransition(StudyError):
    """The requested change makes no sense in the study's status (HTTP 409)."""


def create_study(
    session: Session, spec: StudySpec | dict[str, Any], *, owner_key_id: int | None = None
) -> Study:
    """Validate ``spec``, resolve its scenario and warm start, and insert a ``queued`` study.

    Raises:
        ValueError: naming the invalid field (spec, mission, warm start).
    """
    spec = parse_spec(spec)
    scenario = build_scenario(spec, session)
    warm = resolve_warm_start(spec, session)
    study = Study(
        name=spec.name,
        algorithm=spec.algorithm,
        spec=spec.model_dump(mode="json"),
        scenario=scenario,
        scenario_key=scenario_key(scenario),
        seed=spec.seed,
        batch_size=spec.effective_batch_size,
        status="queued",
        owner_key_id=owner_key_id,
        campaign_id=spec.campaign_id,
        max_evaluations=spec.budget.max_evaluations,
        max_active_seconds=spec.budget.max_active_seconds,
        target_cost=spec.budget.target_cost,
        warm_start_gains=warm,
        created_at=utcnow(),
    )
    session.add(study)
    session.flush()
    return study


def get_study(session: Session, study_id: int, *, for_update: bool = False) -> Study:
    """The study with ``study_id``; raises ``StudyNotFound``."""
    stmt = select(Study).where(Study.id == study_id)
    if for_update:
        stmt = stmt.with_for_update()
    study = session.scalar(stmt)
    if study is None:
        raise StudyNotFound(f"study {study_id} not found")
    return study


def pause_study(session: Session, study_id: int) -> Study:
    """Pause a queued or running study (its scheduler stops at its next check).

    Pausing a paused study is harmless. Raises ``InvalidTransition`` for final studies.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status == "paused":
        return study
    if study.status not in ("queued", "running"):
        raise InvalidTransition(f"study {study_id} is {study.status}; only queued or running studies pause")
    study.status = "paused"
    return study


def resume_study(session: Session, study_id: int) -> Study:
    """Queue a paused study again (a scheduler resumes it from its committed state).

    Resuming a queued or running study is harmless. Raises ``InvalidTransition`` for final studies.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status in ("queued", "running"):
        return study
    if study.status != "paused":
        raise InvalidTransition(f"study {study_id} is {study.status}; only paused studies resume")
    study.status = "queued"
    return study


def cancel_study(session: Session, study_id: int) -> Study:
    """Cancel a study: outstanding trials end ``failed`` ("study cancelled"), best controller stored.

    Cancelling a cancelled study is harmless. Raises ``InvalidTransition`` for completed/failed ones.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status == "cancelled":
        return study
    if study.status in FINAL_STUDY_STATUSES:
        raise InvalidTransition(f"study {study_id} is {study.status}; it cannot be cancelled")
    penalty = parse_spec(study.spec).failure_penalty
    for trial in session.scalars(
        select(Trial).where(Trial.study_id == study.id, Trial.status.not_in(FINAL_TRIAL_STATUSES))
    ):
        fail_trial(session, study, trial, "study cancelled", penalty)
    study.status = "cancelled"
    study.stop_reason = "cancelled"
    study.finished_at = utcnow()
    store_best_controller(session, study)
    return study


def delete_study(session: Session, study_id: int) -> None:
    """Delete a study and its trials. Raises ``InvalidTransition`` while it is running."""
    study = get_study(session, study_id, for_update=True)
    if study.status == "running":
        raise InvalidTransition(f"study {study_id} is running; pause or cancel it first")
    session.execute(delete(Trial).where(Trial.study_id == study_id))
    session.delete(study)


def find_resumable(session: Session, spec: StudySpec) -> Study | None:
    """The newest study with exactly this spec (used by ``hushtune tune`` to resume)."""
    dumped = spec.model_dump(mode="json")
    for study in session.scalars(
        select(Study).where(Study.name == spec.name).order_by(Study.id.desc()).limit(20)
    ):
        if study.spec == dumped:
            return study
    return None
