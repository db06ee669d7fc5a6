"""`/controllers`: named gain sets (manual baseline preloaded, best of each completed study)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response

from api.deps import ControllerId, OwnedController, ReadKey, StoreDep, WriteKey
from api.schemas.controllers import ControllerCreate, ControllerPublic, ControllersPublic
from api.service import controllers as service
from api.service.views import controller_public

router = APIRouter(prefix="/controllers", tags=["controllers"])


@router.get("", response_model=ControllersPublic)
def list_controllers(
    store: StoreDep,
    principal: ReadKey,
    source: Literal["manual", "ziegler-nichols", "study", "user"] | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> ControllersPublic:
    """Controllers, oldest first, optionally by source."""
    rows, count = service.list_controllers(store, source, limit, offset)
    return ControllersPublic(
        data=[controller_public(r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{controller_id}", response_model=ControllerPublic)
def get_controller(controller_id: ControllerId, store: StoreDep, principal: ReadKey) -> ControllerPublic:
    """One controller and its gains."""
    return controller_public(service.get_controller(store, controller_id))


@router.post("", status_code=201, response_model=ControllerPublic)
def create_controller(
    body: ControllerCreate, store: StoreDep, principal: WriteKey, response: Response
) -> ControllerPublic:
    """Store a named gain set."""
    row = service.create_controller(store, body, principal)
    response.headers["Location"] = f"/api/v1/controllers/{row.id}"
    return controller_public(row)


@router.delete("/{controller_id}", status_code=204, response_class=Response)
def delete_controller(controller: OwnedController, store: StoreDep) -> Response:
    """Delete a controller and its evaluations (owner or admin)."""
    service.delete_controller(store, controller)
    return Response(status_code=204)
