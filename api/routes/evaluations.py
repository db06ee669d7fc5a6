"""Controller evaluations: queue one, read its results, its trace and its ground noise map.

The handlers translate: `services.jobs` creates and reads (the scheduler flies the seeds and
stores each flight's trace and map); its errors go to the one mapping of `api/errors.py` (the
`seed` of a trace or map request is located in the query). No handler simulates, and the GET
handlers never write.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated

from fastapi import APIRouter, Query, Response

from api.deps import AuthFirstRoute, ControllerId, EvaluationId, ReadKey, SettingsDep, StoreDep, WriteKey
from api.errors import located
from api.present.evaluations import evaluation as present_evaluation
from api.schemas.evaluations import (
    EvaluationCreate,
    EvaluationPublic,
    EvaluationsPublic,
    NoiseMapPublic,
    TracePublic,
)
from hushtune.limits import INT32_MAX
from services.jobs import payload, queries
from services.studies.spec import MissionWaypoints

router = APIRouter(tags=["evaluations"], route_class=AuthFirstRoute)

Seed = Annotated[
    int | None, Query(ge=0, le=INT32_MAX, description="One of the evaluation's seeds (default: the first).")
]


@router.post("/controllers/{controller_id}/evaluations", status_code=202, response_model=EvaluationPublic)
def create_evaluation(
    controller_id: ControllerId,
    body: EvaluationCreate,
    store: StoreDep,
    settings: SettingsDep,
    principal: WriteKey,
    response: Response,
) -> EvaluationPublic:
    """Fly a controller on a scenario, asynchronously; poll the returned evaluation until `complete`.

    A key may have `HUSHTUNE_API_MAX_UNFINISHED_EVALUATIONS_PER_KEY` queued or running (429 beyond).
    """
    with store.transaction(write=True) as session:
        view = queries.create_evaluation(
            session,
            controller_id,
            # The validator unwraps {"waypoints": [...]}; the model form is read the same for safety.
            mission=body.mission.waypoints if isinstance(body.mission, MissionWaypoints) else body.mission,
            turbulence=body.turbulence,
            seeds=body.seeds,
            cost_weights=body.cost_weights,
            physics=body.physics,
            owner_key_id=principal.key_id,
            max_unfinished=settings.api_max_unfinished_evaluations_per_key,
            admin=principal.is_admin,
        )
    response.headers["Location"] = f"/api/v1/evaluations/{view.id}"
    return present_evaluation(view)


@router.get("/controllers/{controller_id}/evaluations", response_model=EvaluationsPublic)
def list_evaluations(
    controller_id: ControllerId,
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> EvaluationsPublic:
    """Evaluations of a controller, newest first."""
    with store.transaction() as session:
        views, count = queries.list_evaluations(session, controller_id, limit, offset)
    return EvaluationsPublic(
        data=[present_evaluation(v) for v in views],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/evaluations/{evaluation_id}", response_model=EvaluationPublic)
def get_evaluation(evaluation_id: EvaluationId, store: StoreDep, principal: ReadKey) -> EvaluationPublic:
    """Status, cost terms and indicators (mean SPL at receivers, SWL, power, mission time)."""
    with store.transaction() as session:
        return present_evaluation(queries.get_evaluation(session, evaluation_id))


@router.get("/evaluations/{evaluation_id}/trace", response_model=TracePublic)
def get_trace(
    evaluation_id: EvaluationId,
    store: StoreDep,
    principal: ReadKey,
    points: Annotated[int, Query(ge=10, le=20_000)] = 1000,
    seed: Seed = None,
) -> TracePublic:
    """Time series of the flight (position, attitude, rotor speeds, thrust, power, SWL), downsampled."""
    with located("query", "seed"), store.transaction() as session:
        view = payload.trace_of(session, evaluation_id, points, seed)
    return TracePublic(
        evaluation_id=view.evaluation_id,
        seed=view.seed,
        points=view.points,
        step_s=view.step_s,
        waypoints=view.waypoints,
        mean_swl_db=view.mean_swl_db,
        mean_swl_energetic_db=view.mean_swl_energetic_db,
        **view.columns,
    )


@router.get("/evaluations/{evaluation_id}/noise-map", response_model=NoiseMapPublic)
def get_noise_map(
    evaluation_id: EvaluationId, store: StoreDep, principal: ReadKey, seed: Seed = None
) -> NoiseMapPublic:
    """Ground noise map of the flight: time-averaged and maximum SPL per cell."""
    with located("query", "seed"), store.transaction() as session:
        view = payload.noise_map_of(session, evaluation_id, seed)
    return NoiseMapPublic(**asdict(view))
