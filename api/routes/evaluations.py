"""Controller evaluations: queue one, read its results, its trace and its ground noise map.

The handlers translate: `services.jobs` creates and reads (the scheduler flies the seeds and
stores each flight's trace and map), and its errors become HTTP errors here. No handler
simulates, and the GET handlers never write.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from typing import Annotated

from fastapi import APIRouter, Query, Response

from api.deps import ControllerId, EvaluationId, ReadKey, StoreDep, WriteKey
from api.errors import Conflict, NotFound, Unprocessable
from api.present.evaluations import evaluation as present_evaluation
from api.schemas.evaluations import (
    EvaluationCreate,
    EvaluationPublic,
    EvaluationsPublic,
    NoiseMapPublic,
    TracePublic,
)
from hushtune.errors import ConflictError, FieldError, NotFoundError
from services.jobs import payload, queries

router = APIRouter(tags=["evaluations"])

Seed = Annotated[
    int | None, Query(ge=0, le=2**31 - 1, description="One of the evaluation's seeds (default: the first).")
]


@contextmanager
def _translated(query_fields: tuple[str, ...] = ()) -> Iterator[None]:
    """Service errors as HTTP errors; a `FieldError` on one of `query_fields` is located in the query."""
    try:
        yield
    except NotFoundError as exc:
        raise NotFound(str(exc)) from None
    except ConflictError as exc:
        raise Conflict(str(exc)) from None
    except FieldError as exc:
        location = "query" if exc.field in query_fields else "body"
        raise Unprocessable(exc.reason, field=exc.field, location=location) from None


@router.post("/controllers/{controller_id}/evaluations", status_code=202, response_model=EvaluationPublic)
def create_evaluation(
    controller_id: ControllerId,
    body: EvaluationCreate,
    store: StoreDep,
    principal: WriteKey,
    response: Response,
) -> EvaluationPublic:
    """Fly a controller on a scenario, asynchronously; poll the returned evaluation until `complete`."""
    with _translated(), store.transaction(write=True) as session:
        view = queries.create_evaluation(
            session,
            controller_id,
            mission=body.mission,
            turbulence=body.turbulence,
            seeds=body.seeds,
            cost_weights=body.cost_weights,
            owner_key_id=principal.key_id,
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
    with _translated(), store.transaction() as session:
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
    with _translated(), store.transaction() as session:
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
    with _translated(("seed",)), store.transaction() as session:
        view = payload.trace_of(session, evaluation_id, points, seed)
    return TracePublic(
        evaluation_id=view.evaluation_id,
        seed=view.seed,
        points=view.points,
        step_s=view.step_s,
        waypoints=view.waypoints,
        **view.columns,
    )


@router.get("/evaluations/{evaluation_id}/noise-map", response_model=NoiseMapPublic)
def get_noise_map(
    evaluation_id: EvaluationId, store: StoreDep, principal: ReadKey, seed: Seed = None
) -> NoiseMapPublic:
    """Ground noise map of the flight: time-averaged and maximum SPL per cell."""
    with _translated(("seed",)), store.transaction() as session:
        view = payload.noise_map_of(session, evaluation_id, seed)
    return NoiseMapPublic(**asdict(view))
