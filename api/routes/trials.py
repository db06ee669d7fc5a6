"""Trials: a study's trials (sorted, filtered, field-selected) and one trial in full."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from api.deps import AuthFirstRoute, ReadKey, StoreDep, StudyId, TrialId
from api.errors import NotFound, located
from api.present.trials import parse_fields, trial_public, trial_row
from api.schemas.trials import TrialCostsPublic, TrialPublic, TrialsPublic, TrialStatus
from services.store import queries
from services.store.queries import TrialSort
from services.studies.convergence import trial_costs
from services.studies.service import StudyNotFound

router = APIRouter(tags=["trials"], route_class=AuthFirstRoute)

MAX_PAGE = 1000  # trials per page


@router.get("/studies/{study_id}/trials", response_model=TrialsPublic, response_model_exclude_unset=True)
def list_trials(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    sort: TrialSort = "number",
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
    with located("query", "fields"):
        selected = parse_fields(fields)
    with store.transaction() as session:
        count = queries.count_trials(session, study_id, status)
        if count is None:
            raise NotFound(f"study {study_id} not found")
        rows = queries.list_trials(
            session, study_id, fields=selected, sort=sort, status=status, limit=limit, offset=offset
        )
    return TrialsPublic(
        data=[trial_row(r, selected) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/studies/{study_id}/trial-costs", response_model=TrialCostsPublic)
def list_trial_costs(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    points: Annotated[int, Query(ge=2, le=20_000, description="At most this many trials.")] = 4000,
) -> TrialCostsPublic:
    """Every complete trial's (number, cost, active seconds), for the convergence scatter.

    Past `points` trials, each run of consecutive numbers keeps its cheapest and its costliest
    trial, so a study of 100,000 trials is drawn whole in a few thousand points.
    """
    with store.transaction() as session:
        try:
            found = trial_costs(session, study_id, points)
        except StudyNotFound:
            raise NotFound(f"study {study_id} not found") from None
    rows = found.rows
    return TrialCostsPublic(
        count=found.count,
        downsampled=len(rows) < found.count,
        number=[r[0] for r in rows],
        cost=[r[1] for r in rows],
        elapsed_s=[r[2] for r in rows],
    )


@router.get("/trials/{trial_id}", response_model=TrialPublic)
def get_trial(trial_id: TrialId, store: StoreDep, principal: ReadKey) -> TrialPublic:
    """One trial: gains, every cost term, indicators, timings, attempts and worker."""
    with store.transaction() as session:
        trial = queries.get_trial(session, trial_id)
    if trial is None:
        raise NotFound(f"trial {trial_id} not found")
    return trial_public(trial)
