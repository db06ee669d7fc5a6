"""`/studies`: submit, list, read, pause/resume/cancel, delete; convergence, best, events."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Query, Request, Response
from fastapi.responses import StreamingResponse

from api.deps import AuthFirstRoute, OwnedStudy, ReadKey, SettingsDep, StoreDep, StudyId, WriteKey
from api.errors import TooMany
from api.limits import SlotStream, StreamSlots
from api.present.catalog import controller_public
from api.present.events import study_stream
from api.present.scenarios import trial_scenarios_public
from api.present.studies import best_public, convergence_public, pareto_public, study_public, study_summary
from api.schemas.common import NotePatch
from api.schemas.controllers import ControllerPublic
from api.schemas.scenarios import TrialScenariosPublic
from api.schemas.studies import (
    BestPublic,
    ConvergencePublic,
    ParetoPublic,
    StudiesPublic,
    StudyCreated,
    StudyPublic,
    StudyStatus,
    TrialControllerCreate,
)
from api.sse import MEDIA_TYPE
from hushtune.limits import INT32_MAX
from services import catalog
from services.store import queries
from services.store.db import Store
from services.studies import results
from services.studies import service as studies
from services.studies.convergence import convergence
from services.studies.pareto import study_front
from services.studies.scenario_results import trial_scenarios
from services.studies.spec import ALGORITHMS, StudySpec

router = APIRouter(prefix="/studies", tags=["studies"], route_class=AuthFirstRoute)


def _transition(store: Store, study_id: int, action: str) -> Any:
    """Pause, resume or cancel in one unit of work, with the study row locked."""
    with store.transaction(write=True) as session:
        return studies.TRANSITIONS[action](session, study_id)


Algorithm = Literal[ALGORITHMS]  # type: ignore[valid-type]


@router.post("", status_code=201, response_model=StudyCreated)
def create_study(
    spec: StudySpec, store: StoreDep, settings: SettingsDep, principal: WriteKey, response: Response
) -> StudyCreated:
    """Submit a study (a `StudySpec`; everything but name, algorithm and budget has a default)."""
    quota = settings.api_max_concurrent_studies_per_key
    if catalog.needs_preparation([spec]):
        # Refuse an over-quota request before the (slow) preparation; the write below counts again.
        with store.transaction() as session:
            studies.check_study_quota(
                session, principal.key_id, requested=1, limit=quota, admin=principal.is_admin, lock=False
            )
        catalog.prepare_warm_starts(store, [spec])  # outside the write transaction below
    with store.transaction(write=True) as session:
        study = studies.create_study(
            session,
            spec,
            owner_key_id=principal.key_id,
            admin=principal.is_admin,
            max_unfinished=quota,
            check_settings=True,
        )
    response.headers["Location"] = f"/api/v1/studies/{study.id}"
    return StudyCreated(**study_public(study).model_dump())


@router.get("", response_model=StudiesPublic)
def list_studies(
    store: StoreDep,
    principal: ReadKey,
    status: StudyStatus | None = None,
    algorithm: Algorithm | None = None,
    campaign_id: Annotated[int | None, Query(ge=1, le=INT32_MAX)] = None,
    owner_key_id: Annotated[int | None, Query(ge=1, le=INT32_MAX)] = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> StudiesPublic:
    """Studies, newest first, filtered by status, algorithm, campaign or owner."""
    with store.transaction() as session:
        rows, count = queries.list_studies(
            session,
            status=status,
            algorithm=algorithm,
            campaign_id=campaign_id,
            owner_key_id=owner_key_id,
            limit=limit,
            offset=offset,
        )
    return StudiesPublic(
        data=[study_summary(r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{study_id}", response_model=StudyPublic)
def get_study(study_id: StudyId, store: StoreDep, principal: ReadKey) -> StudyPublic:
    """A study: spec, status and progress (evaluations, active time, evaluations/s, ETA, best)."""
    with store.transaction() as session:
        study = studies.get_study(session, study_id)
        number = queries.trial_number(session, study.best_trial_id)
    return study_public(study, number)


@router.patch("/{study_id}", response_model=StudyPublic)
def patch_study(body: NotePatch, study: OwnedStudy, store: StoreDep) -> StudyPublic:
    """Change a study's note (owner or admin; any status)."""
    with store.transaction(write=True) as session:
        updated = studies.set_study_note(session, study.id, body.note)
        number = queries.trial_number(session, updated.best_trial_id)
        return study_public(updated, number)


@router.post("/{study_id}/pause", response_model=StudyPublic)
def pause_study(study: OwnedStudy, store: StoreDep) -> StudyPublic:
    """Pause a queued or running study (the scheduler stops at the next batch boundary)."""
    return study_public(_transition(store, study.id, "pause"))


@router.post("/{study_id}/resume", response_model=StudyPublic)
def resume_study(study: OwnedStudy, store: StoreDep) -> StudyPublic:
    """Resume a paused study (409 for a completed, failed or cancelled one)."""
    return study_public(_transition(store, study.id, "resume"))


@router.post("/{study_id}/cancel", response_model=StudyPublic)
def cancel_study(study: OwnedStudy, store: StoreDep) -> StudyPublic:
    """Cancel a study for good (its trials so far are kept)."""
    return study_public(_transition(store, study.id, "cancel"))


@router.delete("/{study_id}", status_code=204, response_class=Response)
def delete_study(study: OwnedStudy, store: StoreDep) -> Response:
    """Delete a study and its trials (owner or admin; not while it runs)."""
    with store.transaction(write=True) as session:
        studies.delete_study(session, study.id)
    return Response(status_code=204)


@router.get("/{study_id}/convergence", response_model=ConvergencePublic)
def get_convergence(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    x: Literal["evaluations", "wall_time"] = "evaluations",
    points: Annotated[int, Query(ge=2, le=5000)] = 200,
) -> ConvergencePublic:
    """Best-so-far cost against evaluations or active wall time, downsampled to `points`."""
    with store.transaction() as session:
        return convergence_public(convergence(session, study_id, x, points))


@router.get("/{study_id}/best", response_model=BestPublic)
def get_best(study_id: StudyId, store: StoreDep, principal: ReadKey) -> BestPublic:
    """Best gains and their cost decomposition beside the study's stored baseline (its warm start)."""
    with store.transaction() as session:
        return best_public(results.best_against_baseline(session, study_id))


@router.get("/{study_id}/scenarios", response_model=TrialScenariosPublic)
def get_scenarios(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    trial: Annotated[
        int | None, Query(ge=0, le=INT32_MAX, description="A trial number (default: the best trial).")
    ] = None,
) -> TrialScenariosPublic:
    """A scenario-set study's trial (default: the best): every scenario's cost, weight and terms, and
    the held-out report once the study has ended (409 for a one-scenario study)."""
    with store.transaction() as session:
        return trial_scenarios_public(trial_scenarios(session, study_id, trial))
@router.get("/{study_id}/pareto", response_model=ParetoPublic)
def get_pareto(
    study_id: StudyId,
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=5000)] = 100,
    offset: Annotated[int, Query(ge=0, le=INT32_MAX)] = 0,
    history_points: Annotated[int, Query(ge=2, le=5000)] = 200,
) -> ParetoPublic:
    """The Pareto front of a multi-objective study (409 for a single-objective one), a page at a
    time, the knee point marked, and its hypervolume over the generations (downsampled to
    `history_points`, the last one kept)."""
    with store.transaction() as session:
        return pareto_public(
            study_front(session, study_id, limit=limit, offset=offset, history_points=history_points)
        )


@router.post("/{study_id}/trials/{number}/controller", status_code=201, response_model=ControllerPublic)
def save_trial_controller(
    study_id: StudyId,
    number: Annotated[int, Path(ge=0, le=INT32_MAX)],
    body: TrialControllerCreate,
    store: StoreDep,
    principal: WriteKey,
    response: Response,
) -> ControllerPublic:
    """Save a complete trial's gains (a point of the front, say) as a controller that remembers it."""
    with store.transaction(write=True) as session:
        studies.get_study(session, study_id)
        row = catalog.controller_from_trial(
            session, study_id=study_id, number=number, name=body.name, description=body.description,
            owner_key_id=principal.key_id,
        )
    response.headers["Location"] = f"/api/v1/controllers/{row.id}"
    return controller_public(row)


@router.get(
    "/{study_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {MEDIA_TYPE: {"schema": {"type": "string"}}}, "description": "Event stream"}},
)
def study_events(
    study_id: StudyId,
    request: Request,
    store: StoreDep,
    settings: SettingsDep,
    principal: ReadKey,
    max_seconds: Annotated[float | None, Query(gt=0, le=86_400)] = None,
) -> StreamingResponse:
    """Server-Sent Events: `progress` on every change, `best` on each new best, `end` when final.

    Each key may hold `HUSHTUNE_API_MAX_STREAMS_PER_KEY` open streams at once (429 beyond).
    """
    with store.transaction() as session:
        studies.get_study(session, study_id)  # 404 before the stream starts
    # One slot per open stream of the caller (a key, or an anonymous client's address).
    client = request.client.host if request.client else "-"
    holder = f"key:{principal.key_id}" if principal else f"anonymous:{client}"
    slots: StreamSlots = request.app.state.streams
    if not slots.acquire(holder):
        raise TooMany(
            f"this caller already has {slots.per_holder} open event streams (limit {slots.per_holder})",
            headers={"Retry-After": str(settings.api_retry_after_s)},
        )
    limit = min(max_seconds or settings.api_sse_max_s, settings.api_sse_max_s)
    stream = study_stream(store, study_id, request, settings.api_sse_interval_s, limit)
    return SlotStream(
        stream,
        release=lambda: slots.release(holder),
        media_type=MEDIA_TYPE,
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
