"""Trials: a study's trials (sorted, filtered, field-selected) and one trial in full."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from api.deps import ReadKey, StoreDep, StudyId, TrialId
from api.errors import Unprocessable
from api.schemas.trials import TrialPublic, TrialRow, TrialsPublic, TrialStatus
from api.service import trials as service
from api.service.views import trial_public

router = APIRouter(tags=["trials"])

MAX_PAGE = 1000  # trials per page


@router.get("/studies/{study_id}/trials", response_model=TrialsPublic, response_model_exclude_unset=True)
def list_trials(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    sort: service.TrialSort = "number",
    status: TrialStatus | None = None,
    fields: Annotated[
        str | None,
        Query(
            max_length=500,
            description="Comma-separated fields, e.g. `number,cost,terms` (default: a summary).",
        ),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE)] = 100,
    offset: Annotated[int, Query(ge=0, le=10_000_000)] = 0,
) -> TrialsPublic:
    """A page of a study's trials, by number or cost (`-` for descending)."""
    try:
        selected = service.parse_fields(fields)
    except ValueError as exc:
        raise Unprocessable(str(exc), field="fields", location="query") from None
    rows, count = service.list_trials(
        store, study_id, sort=sort, status=status, fields=selected, limit=limit, offset=offset
    )
    return TrialsPublic(
        data=[TrialRow(**r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/trials/{trial_id}", response_model=TrialPublic)
def get_trial(trial_id: TrialId, store: StoreDep, principal: ReadKey) -> TrialPublic:
    """One trial: gains, every cost term, indicators, timings, attempts and worker."""
    return trial_public(service.get_trial(store, trial_id))
