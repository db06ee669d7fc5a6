"""Trials: a study's trials (sorted, filtered, field-selected, exported), its gain importances, one trial."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query
from fastapi.responses import StreamingResponse

from api.deps import AuthFirstRoute, ReadKey, StoreDep, StudyId, TrialId
from api.errors import NotFound, located
from api.present.trials import EXPORT_MEDIA, export_chunks, parse_fields, trial_public, trial_row
from api.schemas.trials import (
    ExportFormat,
    ImportancePublic,
    ImportancesPublic,
    TrialCostsPublic,
    TrialPublic,
    TrialSort,
    TrialsPublic,
    TrialStatus,
)
from hushtune.errors import FieldError
from services.store import queries
from services.store.queries import TrialFilter
from services.studies.convergence import trial_costs
from services.studies.importance import METHOD, Scale, study_importances
from services.studies.service import StudyNotFound

router = APIRouter(tags=["trials"], route_class=AuthFirstRoute)

MAX_PAGE = 1000  # trials per page
Cost = Annotated[float | None, Query(allow_inf_nan=False, description="A cost bound (inclusive).")]


def trial_filter(
    status: TrialStatus | None = None,
    aborted: Annotated[
        bool | None, Query(description="true: only flights that stopped early; false: only the others.")
    ] = None,
    cost_min: Cost = None,
    cost_max: Cost = None,
    reason: Annotated[
        str | None,
        Query(
            max_length=200, description="Case-insensitive text in the abort reason or a failed trial's error."
        ),
    ] = None,
) -> TrialFilter:
    """The filter query parameters shared by the listing and the export."""
    if cost_min is not None and cost_max is not None and cost_min > cost_max:
        with located("query", "cost_max"):
            raise FieldError("cost_max", f"must be at least cost_min ({cost_min:g})")
    return TrialFilter(
        status=status, aborted=aborted, cost_min=cost_min, cost_max=cost_max, reason=reason or None
    )


Filters = Annotated[TrialFilter, Depends(trial_filter)]


@router.get("/studies/{study_id}/trials", response_model=TrialsPublic, response_model_exclude_unset=True)
def list_trials(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    filters: Filters,
    sort: TrialSort = "number",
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
    """A page of a study's trials matching the filters, sorted by any column (`-` for descending).

    Trials without a value in the sort column (unfinished ones; failed ones for a term) come last.
    """
    with located("query", "fields"):
        selected = parse_fields(fields)
    with store.transaction() as session:
        count = queries.count_matching(session, study_id, filters)
        if count is None:
            raise NotFound(f"study {study_id} not found")
        rows = queries.list_trials(
            session,
            study_id,
            fields=selected,
            sort=sort,
            filters=filters,
            limit=limit,
            offset=offset,
            total=count,
        )
    return TrialsPublic(
        data=[trial_row(r, selected) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/studies/{study_id}/trials/export", response_class=StreamingResponse)
def export_trials(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    filters: Filters,
    format: ExportFormat = "csv",
    sort: TrialSort = "number",
) -> StreamingResponse:
    """Every trial matching the filters as CSV or JSON, streamed (the listing's filters and sort).

    CSV: one row per trial; the terms of Eq. 17, the indicators and the 15 gains (in
    `GAIN_NAMES` order) are columns of their own. JSON: an array of the listing's rows with every
    field (`terms`, `indicators`, `gains` as name-to-value objects).
    """
    with store.transaction() as session:
        if queries.get_study(session, study_id) is None:
            raise NotFound(f"study {study_id} not found")
    return StreamingResponse(
        export_chunks(store, study_id, format, sort=sort, filters=filters),
        media_type=EXPORT_MEDIA[format],
        headers={"Content-Disposition": f'attachment; filename="study-{study_id}-trials.{format}"'},
    )


@router.get("/studies/{study_id}/importances", response_model=ImportancesPublic)
def get_importances(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    scale: Scale = "log",
    bins: Annotated[int, Query(ge=2, le=64, description="Quantile bins per gain.")] = 16,
    max_trials: Annotated[
        int, Query(ge=100, le=100_000, description="At most this many trials (every k-th).")
    ] = 20_000,
) -> ImportancesPublic:
    """How much of the cost's variance each gain explains alone (fANOVA main effects on the stored trials)."""
    with store.transaction() as session, located("query", "bins"):
        try:
            found = study_importances(session, study_id, scale=scale, bins=bins, max_trials=max_trials)
        except StudyNotFound:
            raise NotFound(f"study {study_id} not found") from None
    return ImportancesPublic(
        method=METHOD,
        scale=found.scale,
        trials_used=found.trials_used,
        trials_complete=found.trials_complete,
        bins=found.result.bins,
        explained=found.result.explained,
        data=[ImportancePublic(gain=g, importance=i, first_order=s) for g, i, s in found.ranked()],
    )


@router.get("/studies/{study_id}/trial-costs", response_model=TrialCostsPublic)
def list_trial_costs(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    points: Annotated[int, Query(ge=2, le=20_000, description="At most this many trials.")] = 4000,
) -> TrialCostsPublic:
    """Every complete trial's (number, cost, active seconds, abort reason), for the convergence scatter.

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
        abort_reason=[r[3] for r in rows],
    )


@router.get("/trials/{trial_id}", response_model=TrialPublic)
def get_trial(trial_id: TrialId, store: StoreDep, principal: ReadKey) -> TrialPublic:
    """One trial: gains, every cost term, indicators, timings, attempts and worker."""
    with store.transaction() as session:
        trial = queries.get_trial(session, trial_id)
    if trial is None:
        raise NotFound(f"trial {trial_id} not found")
    return trial_public(trial)
