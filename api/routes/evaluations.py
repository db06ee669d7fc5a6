"""Controller evaluations: queue one, read its results, its trace and its ground noise map."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response

from api.deps import ControllerId, EvaluationId, ReadKey, StoreDep, WriteKey
from api.schemas.evaluations import (
    EvaluationCreate,
    EvaluationPublic,
    EvaluationsPublic,
    NoiseMapPublic,
    TracePublic,
)
from api.service import evaluations as service

router = APIRouter(tags=["evaluations"])

Seed = Annotated[
    int | None, Query(ge=0, le=2**31 - 1, description="One of the evaluation's seeds (default: the first).")
]


@router.post("/controllers/{controller_id}/evaluations", status_code=202, response_model=EvaluationPublic)
def create_evaluation(
    controller_id: ControllerId,
    body: EvaluationCreate,
    request: Request,
    store: StoreDep,
    principal: WriteKey,
    response: Response,
) -> EvaluationPublic:
    """Fly a controller on a scenario, asynchronously; poll the returned evaluation until `complete`."""
    row = service.create_evaluation(store, controller_id, body, principal)
    runner = getattr(request.app.state, "runner", None)
    if runner is not None:
        runner.wake()
    response.headers["Location"] = f"/api/v1/evaluations/{row.id}"
    return service.evaluation_public(row)


@router.get("/controllers/{controller_id}/evaluations", response_model=EvaluationsPublic)
def list_evaluations(
    controller_id: ControllerId,
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> EvaluationsPublic:
    """Evaluations of a controller, newest first."""
    rows, count = service.list_evaluations(store, controller_id, limit, offset)
    return EvaluationsPublic(
        data=[service.evaluation_public(r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/evaluations/{evaluation_id}", response_model=EvaluationPublic)
def get_evaluation(evaluation_id: EvaluationId, store: StoreDep, principal: ReadKey) -> EvaluationPublic:
    """Status, cost terms and indicators (mean SPL at receivers, SWL, power, mission time)."""
    row, _ = service.get_evaluation(store, evaluation_id)
    return service.evaluation_public(row)


@router.get("/evaluations/{evaluation_id}/trace", response_model=TracePublic)
def get_trace(
    evaluation_id: EvaluationId,
    store: StoreDep,
    principal: ReadKey,
    points: Annotated[int, Query(ge=10, le=20_000)] = 1000,
    seed: Seed = None,
) -> TracePublic:
    """Time series of the flight (position, attitude, rotor speeds, thrust, power, SWL), downsampled."""
    return service.trace_of(store, evaluation_id, points, seed)


@router.get("/evaluations/{evaluation_id}/noise-map", response_model=NoiseMapPublic)
def get_noise_map(
    evaluation_id: EvaluationId, store: StoreDep, principal: ReadKey, seed: Seed = None
) -> NoiseMapPublic:
    """Ground noise map of the flight: time-averaged and maximum SPL per cell."""
    return service.noise_map_of(store, evaluation_id, seed)
