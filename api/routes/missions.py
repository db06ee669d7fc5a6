"""`/missions`: the packaged paper missions and users' validated waypoint lists."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from api.deps import AuthFirstRoute, ReadKey, StoreDep, WriteKey
from api.errors import NotFound
from api.present.catalog import mission_public
from api.schemas.missions import MissionCreate, MissionPublic, MissionsPublic
from services import catalog
from services.store import queries
from services.studies.spec import MissionName

router = APIRouter(prefix="/missions", tags=["missions"], route_class=AuthFirstRoute)


@router.get("", response_model=MissionsPublic)
def list_missions(
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> MissionsPublic:
    """Stored missions (the two paper missions first)."""
    with store.transaction() as session:
        rows, count = queries.list_missions(session, limit=limit, offset=offset)
    return MissionsPublic(
        data=[mission_public(r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{mission}", response_model=MissionPublic)
def get_mission(
    mission: Annotated[MissionName, Path(description="Mission id or name.")],
    store: StoreDep,
    principal: ReadKey,
) -> MissionPublic:
    """One mission, by id or name."""
    with store.transaction() as session:
        row = queries.find_mission(session, mission)
    if row is None:
        raise NotFound(f"mission {mission!r} not found")
    return mission_public(row)


@router.post("", status_code=201, response_model=MissionPublic)
def create_mission(
    body: MissionCreate, store: StoreDep, principal: WriteKey, response: Response
) -> MissionPublic:
    """Store a mission (waypoints are checked as the simulator would)."""
    with store.transaction(write=True) as session:
        row = catalog.create_mission(
            session,
            name=body.name,
            description=body.description,
            waypoints=[w.model_dump() for w in body.waypoints],
            owner_key_id=principal.key_id,
        )
    response.headers["Location"] = f"/api/v1/missions/{row.id}"
    return mission_public(row)
