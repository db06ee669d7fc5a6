"""Study service functions: create, list, read, pause/resume/cancel, delete.

Writes go through `services.studies.service` (shared with the CLI) inside one unit of work each,
with the study row locked, so a request racing the scheduler either applies completely or answers
409; nothing is half-written.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import func, select, update

from api.deps import Principal
from api.errors import Conflict, NotFound, TooMany, Unprocessable
from services.store.db import Store
from services.store.models import Campaign, Controller, Study, Trial
from services.studies.spec import StudySpec


def value_error_field(exc: ValueError, default: str) -> tuple[str, str]:
    """Split `"field: reason"` messages of the study service into (field, reason)."""
    text = str(exc)
    head, sep, tail = text.partition(": ")
    if sep and head and " " not in head.strip():
        return head.strip(), tail
    return default, text


def _check_optimizer(spec: StudySpec, warm: list[float] | None) -> None:
    """Build the optimizer once so that bad settings are a 422 now, not a failed study later."""
    try:
        from services.optimizers import make_optimizer
    except ImportError:  # optimizers not installed yet: the scheduler will report it
        return
    try:
        import numpy as np

        make_optimizer(
            spec.optimizer_spec(),
            dim=15,
            bounds=spec.bounds(),
            seed=spec.seed,
            warm_start=None if warm is None else np.asarray(warm, dtype=float),
        )
    except (ValueError, TypeError) as exc:
        field, reason = value_error_field(ValueError(str(exc)), "settings")
        if not field.startswith(("settings", "search_box", "warm_start", "algorithm")):
            field = "settings"
        raise Unprocessable(reason, field=field) from None


def create_study(store: Store, spec: StudySpec, owner: Principal, max_active: int | None = None) -> Study:
    """Check the spec against the stored missions, controllers and campaigns; insert a `queued` study.

    Delegates to `services.studies.service.create_study` (the CLI's path too), after building the
    optimizer once so bad settings are a 422 now rather than a failed study later.

    Raises:
        Unprocessable: a mission, controller, campaign or setting the spec names does not resolve.
    """
    from services.studies import service as studies

    with store.transaction(write=True) as session:
        if max_active is not None and not owner.is_admin:
            active = session.scalar(
                select(func.count())
                .select_from(Study)
                .where(Study.owner_key_id == owner.key_id, Study.status.in_(("queued", "running", "paused")))
            )
            if (active or 0) >= max_active:
                raise TooMany(f"this key already has {active} unfinished studies (limit {max_active})")
        if spec.campaign_id is not None:
            campaign = session.get(Campaign, spec.campaign_id)
            if campaign is None:
                raise Unprocessable(f"no campaign {spec.campaign_id}", field="campaign_id")
            if not owner.owns(campaign.owner_key_id):
                raise Unprocessable(
                    f"campaign {spec.campaign_id} belongs to another API key", field="campaign_id"
                )
        try:
            study = studies.create_study(session, spec, owner_key_id=owner.key_id)
        except (ValueError, TypeError) as exc:
            field, reason = value_error_field(ValueError(str(exc)), "mission")
            raise Unprocessable(reason, field=field) from None
        _check_optimizer(spec, study.warm_start_gains)
        return study


def get_study(store: Store, study_id: int) -> tuple[Study, int | None]:
    """A study and the number of its best trial.

    Raises:
        NotFound: no such study.
    """
    with store.transaction() as session:
        study = session.get(Study, study_id)
        if study is None:
            raise NotFound(f"study {study_id} not found")
        number = None
        if study.best_trial_id is not None:
            number = session.scalar(select(Trial.number).where(Trial.id == study.best_trial_id))
        return study, number


def list_studies(
    store: Store,
    *,
    status: str | None,
    algorithm: str | None,
    campaign_id: int | None,
    owner_key_id: int | None,
    limit: int,
    offset: int,
) -> tuple[list[Any], int]:
    """Studies matching the filters, newest first, and the total count."""
    cols = (
        Study.id,
        Study.name,
        Study.algorithm,
        Study.status,
        Study.owner_key_id,
        Study.campaign_id,
        Study.created_at,
        Study.n_complete,
        Study.n_failed,
        Study.max_evaluations,
        Study.max_active_seconds,
        Study.target_cost,
        Study.active_seconds,
        Study.best_cost,
        Study.best_trial_id,
    )
    where = []
    if status is not None:
        where.append(Study.status == status)
    if algorithm is not None:
        where.append(Study.algorithm == algorithm)
    if campaign_id is not None:
        where.append(Study.campaign_id == campaign_id)
    if owner_key_id is not None:
        where.append(Study.owner_key_id == owner_key_id)
    with store.transaction() as session:
        count = session.scalar(select(func.count()).select_from(Study).where(*where)) or 0
        rows = session.execute(
            select(*cols)
            .where(*where)
            .order_by(Study.created_at.desc(), Study.id.desc())
            .limit(limit)
            .offset(offset)
        ).all()
    return list(rows), int(count)


def transition(store: Store, study: Study, action: str) -> Study:
    """Apply pause, resume or cancel (`services.studies.service`) to a study the caller owns.

    Raises:
        NotFound: the study vanished.
        Conflict: the study's status does not allow the action (e.g. resume a completed study).
    """
    from services.studies import service as studies

    fn = {"pause": studies.pause_study, "resume": studies.resume_study, "cancel": studies.cancel_study}[
        action
    ]
    with store.transaction(write=True) as session:
        try:
            return fn(session, study.id)
        except studies.StudyNotFound as exc:
            raise NotFound(str(exc)) from None
        except studies.InvalidTransition as exc:
            raise Conflict(str(exc)) from None


def delete_study(store: Store, study: Study) -> None:
    """Delete a study and its trials; refused while it runs or a scheduler holds it.

    Raises:
        Conflict: the study is running or leased.
    """
    from services.studies import service as studies

    now = dt.datetime.now(dt.UTC)
    with store.transaction(write=True) as session:
        current = session.get(Study, study.id)
        if current is None:
            raise NotFound(f"study {study.id} not found")
        leased = current.lease_owner is not None and (
            current.lease_expires_at is not None and current.lease_expires_at > now
        )
        if leased and current.status != "running":
            raise Conflict(f"study {study.id} is held by a scheduler; retry in a few seconds")
        # Controllers taken from the study outlive it.
        session.execute(update(Controller).where(Controller.study_id == study.id).values(study_id=None))
        try:
            studies.delete_study(session, study.id)
        except studies.StudyNotFound as exc:
            raise NotFound(str(exc)) from None
        except studies.InvalidTransition as exc:
            raise Conflict(str(exc)) from None
