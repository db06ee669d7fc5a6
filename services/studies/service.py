"""Study service functions: create a study, pause, resume, cancel, delete.

These are the write paths the CLI and the REST API share. Each takes an open
session (the caller's unit of work, ``Store.transaction(write=True)``) and
raises errors of the ``hushtune.errors`` family the caller maps to its own
terms: ``FieldError`` (HTTP 422, CLI exit 2), ``StudyNotFound`` (404),
``InvalidTransition`` (409), ``TooManyStudies`` (429).

Transitions: ``queued -> running`` (a scheduler took it), ``running|queued ->
paused`` (pause), ``paused -> queued`` (resume), any non-final -> ``cancelled``,
``running -> completed|failed`` (the scheduler). Final states stay final.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

import numpy as np
from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from hushtune.errors import ConflictError, FieldError, HushtuneError, NotFoundError, QuotaExceeded
from hushtune.names import N_GAINS, StudyStatus
from services.store import queries
from services.store.models import FINAL_STUDY_STATUSES, FINAL_TRIAL_STATUSES, Controller, Study, Trial, utcnow
from services.studies.records import fail_trial, store_best_controller
from services.studies.resolve import build_scenario, resolve_warm_start, scenario_key
from services.studies.scenario_sets import build_scenario_set
from services.studies.spec import StudySpec, check_note, parse_spec


class StudyError(HushtuneError):
    """Root of the study service's errors."""


class StudyNotFound(StudyError, NotFoundError):
    """No study with that id (HTTP 404)."""


class InvalidTransition(StudyError, ConflictError):
    """The requested change makes no sense in the study's status (HTTP 409)."""


class TooManyStudies(StudyError, QuotaExceeded):
    """The owner already has as many unfinished studies as allowed (HTTP 429)."""


def check_study_quota(
    session: Session,
    owner_key_id: int | None,
    *,
    requested: int,
    limit: int | None,
    admin: bool = False,
    lock: bool = True,
) -> None:
    """Refuse ``requested`` new studies that would take ``owner_key_id`` past ``limit`` unfinished ones.

    Call it in the write transaction that inserts the studies, before inserting anything: it locks
    the key's row (``queries.lock_api_key``), so that concurrent requests of one key are counted
    in turn and cannot overshoot together. No limit binds the CLI (no owner) or an admin key.
    ``lock=False``: an early check in a read transaction (before slow work), never the one that
    admits.

    Raises:
        TooManyStudies: the owner's queued, running and paused studies plus ``requested`` pass ``limit``.
    """
    if limit is None or owner_key_id is None or admin:
        return
    if lock:
        queries.lock_api_key(session, owner_key_id)
    active = queries.count_unfinished_studies(session, owner_key_id)
    if active + requested > limit:
        raise TooManyStudies("unfinished studies", active, requested, limit)


def check_optimizer(spec: StudySpec, warm_start: list[float] | None) -> None:
    """Build the optimizer once, so that bad settings are refused now, not as a failed study later.

    Raises:
        FieldError: naming ``settings`` (the optimizer's own message is the reason).
    """
    from services.optimizers import make_optimizer

    try:
        make_optimizer(
            spec.optimizer_spec(),
            dim=N_GAINS,
            bounds=spec.bounds(),
            seed=spec.seed,
            warm_start=None if warm_start is None else np.asarray(warm_start, dtype=float),
        )
    except FieldError:
        raise
    except (ValueError, TypeError) as exc:
        raise FieldError("settings", str(exc)) from None


def create_study(
    session: Session,
    spec: StudySpec | dict[str, Any],
    *,
    owner_key_id: int | None = None,
    admin: bool = False,
    max_unfinished: int | None = None,
    check_settings: bool = False,
) -> Study:
    """Validate ``spec``, resolve its scenario and warm start, and insert a ``queued`` study.

    Args:
        session: the caller's write unit of work.
        spec: the study as submitted.
        owner_key_id: the API key the study belongs to (None: made from the CLI).
        admin: the owner is an admin (no cap; may use any campaign).
        max_unfinished: most queued, running or paused studies one owner may have
            (:func:`check_study_quota`; None: no limit, as for a campaign's studies, which its
            creation counted all at once).
        check_settings: build the optimizer once (:func:`check_optimizer`), so that bad settings
            are refused now (HTTP 422, CLI exit 2) rather than failing the study when it first runs
            (which the scheduler does for any study stored without the check).

    Raises:
        FieldError: naming the invalid field (spec, mission, warm start, campaign, settings).
        TooManyStudies: the owner is at ``max_unfinished``.
    """
    spec = parse_spec(spec)
    check_study_quota(session, owner_key_id, requested=1, limit=max_unfinished, admin=admin)
    if spec.campaign_id is not None:
        campaign = queries.get_campaign(session, spec.campaign_id)
        if campaign is None:
            raise FieldError("campaign_id", f"no campaign {spec.campaign_id}")
        if owner_key_id is not None and not admin and campaign.owner_key_id != owner_key_id:
            raise FieldError("campaign_id", f"campaign {spec.campaign_id} belongs to another API key")
    scenario = build_scenario(spec, session)
    scenario_set = build_scenario_set(spec, session)
    warm = resolve_warm_start(spec, session)
    if check_settings:
        check_optimizer(spec, warm)
    study = Study(
        name=spec.name,
        algorithm=spec.algorithm,
        spec=spec.model_dump(mode="json"),
        scenario=scenario,
        scenario_key=scenario_key(scenario),
        scenario_set=scenario_set,
        seed=spec.seed,
        batch_size=spec.effective_batch_size,
        status=StudyStatus.QUEUED,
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
    if study.status == StudyStatus.PAUSED:
        return study
    if study.status not in (StudyStatus.QUEUED, StudyStatus.RUNNING):
        raise InvalidTransition(f"study {study_id} is {study.status}; only queued or running studies pause")
    study.status = StudyStatus.PAUSED
    return study


def resume_study(session: Session, study_id: int) -> Study:
    """Queue a paused study again (a scheduler resumes it from its committed state).

    Resuming a queued or running study is harmless. Raises ``InvalidTransition`` for final studies.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status in (StudyStatus.QUEUED, StudyStatus.RUNNING):
        return study
    if study.status != StudyStatus.PAUSED:
        raise InvalidTransition(f"study {study_id} is {study.status}; only paused studies resume")
    study.status = StudyStatus.QUEUED
    return study


def cancel_study(session: Session, study_id: int) -> Study:
    """Cancel a study: outstanding trials end ``failed`` ("study cancelled"), best controller stored.

    Cancelling a cancelled study is harmless. Raises ``InvalidTransition`` for completed/failed ones.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status == StudyStatus.CANCELLED:
        return study
    if study.status in FINAL_STUDY_STATUSES:
        raise InvalidTransition(f"study {study_id} is {study.status}; it cannot be cancelled")
    penalty = parse_spec(study.spec).failure_penalty
    for trial in session.scalars(
        select(Trial).where(Trial.study_id == study.id, Trial.status.not_in(FINAL_TRIAL_STATUSES))
    ):
        fail_trial(session, study, trial, "study cancelled", penalty)
    study.status = StudyStatus.CANCELLED
    study.stop_reason = StudyStatus.CANCELLED
    study.finished_at = utcnow()
    store_best_controller(session, study)
    return study


def set_study_note(session: Session, study_id: int, note: str) -> Study:
    """Replace a study's note (any status: a note is about the study, not part of its run).

    Raises:
        FieldError: naming ``note`` (:func:`services.studies.spec.check_note`).
        StudyNotFound: no such study.
    """
    check_note(note)
    study = get_study(session, study_id, for_update=True)
    study.note = note
    return study


TRANSITIONS = {"pause": pause_study, "resume": resume_study, "cancel": cancel_study}
"""The status changes a user may ask for, by name."""


def delete_study(session: Session, study_id: int) -> None:
    """Delete a study and its trials; controllers taken from it outlive it.

    Raises:
        StudyNotFound: no such study.
        InvalidTransition: the study is running, or a scheduler still holds its lease.
    """
    study = get_study(session, study_id, for_update=True)
    if study.status == StudyStatus.RUNNING:
        raise InvalidTransition(f"study {study_id} is running; pause or cancel it first")
    now = dt.datetime.now(dt.UTC)
    if study.lease_owner is not None and study.lease_expires_at is not None and study.lease_expires_at > now:
        raise InvalidTransition(f"study {study_id} is held by a scheduler; retry in a few seconds")
    session.execute(update(Controller).where(Controller.study_id == study_id).values(study_id=None))
    session.execute(delete(Trial).where(Trial.study_id == study_id))
    session.delete(study)


def _given(spec: dict[str, Any]) -> dict[str, Any]:
    """A stored spec without its null top-level fields: a field added later (``scenarios``) is
    null in a new spec and missing from one stored before it, and both mean its default."""
    return {k: v for k, v in spec.items() if v is not None}


def find_resumable(session: Session, spec: StudySpec) -> Study | None:
    """The newest study with exactly this spec (used by ``hushtune tune`` to resume)."""
    dumped = _given(spec.model_dump(mode="json"))
    for study in queries.find_studies_named(session, spec.name):
        if _given(study.spec) == dumped:
            return study
    return None
