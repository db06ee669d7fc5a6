"""`/controllers`: named gain sets (manual baseline preloaded, best of each completed study)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response

from api.deps import AuthFirstRoute, ControllerId, OwnedController, ReadKey, StoreDep, WriteKey
from api.errors import NotFound
from api.present.catalog import controller_public
from api.schemas.common import NotePatch
from api.schemas.controllers import ControllerCreate, ControllerPublic, ControllersPublic
from services import catalog
from services.gains import as_vector
from services.store import queries

router = APIRouter(prefix="/controllers", tags=["controllers"], route_class=AuthFirstRoute)


@router.get("", response_model=ControllersPublic)
def list_controllers(
    store: StoreDep,
    principal: ReadKey,
    source: Literal["manual", "ziegler-nichols", "study", "user"] | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> ControllersPublic:
    """Controllers, oldest first, optionally by source."""
    with store.transaction() as session:
        rows, count = queries.list_controllers(session, source=source, limit=limit, offset=offset)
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
    with store.transaction() as session:
        row = queries.get_controller(session, controller_id)
    if row is None:
        raise NotFound(f"controller {controller_id} not found")
    return controller_public(row)


@router.post("", status_code=201, response_model=ControllerPublic)
def create_controller(
    body: ControllerCreate, store: StoreDep, principal: WriteKey, response: Response
) -> ControllerPublic:
    """Store a named gain set."""
    with store.transaction(write=True) as session:
        row = catalog.create_controller(
            session,
            name=body.name,
            description=body.description,
            gains=as_vector(body.gains),  # either form (the validator names a list)
            owner_key_id=principal.key_id,
        )
    response.headers["Location"] = f"/api/v1/controllers/{row.id}"
    return controller_public(row)


@router.patch("/{controller_id}", response_model=ControllerPublic)
def patch_controller(body: NotePatch, controller: OwnedController, store: StoreDep) -> ControllerPublic:
    """Change a controller's note (owner or admin)."""
    with store.transaction(write=True) as session:
        return controller_public(catalog.set_controller_note(session, controller.id, body.note))


@router.delete("/{controller_id}", status_code=204, response_class=Response)
def delete_controller(controller: OwnedController, store: StoreDep) -> Response:
    """Delete a controller and its evaluations (owner or admin)."""
    with store.transaction(write=True) as session:
        catalog.delete_controller(session, controller.id)
    return Response(status_code=204)
