"""`/missions`: the packaged paper missions and users' validated waypoint lists."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from api.deps import ReadKey, StoreDep, WriteKey
from api.schemas.missions import MissionCreate, MissionPublic, MissionsPublic
from api.service import missions as service
from api.service.views import mission_public

router = APIRouter(prefix="/missions", tags=["missions"])


@router.get("", response_model=MissionsPublic)
def list_missions(
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> MissionsPublic:
    """Stored missions (the two paper missions first)."""
    rows, count = service.list_missions(store, limit, offset)
    return MissionsPublic(
        data=[mission_public(r) for r in rows],
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{mission}", response_model=MissionPublic)
def get_mission(
    mission: Annotated[str, Path(min_length=1, max_length=100, description="Mission id or name.")],
    store: StoreDep,
    principal: ReadKey,
) -> MissionPublic:
    """One mission, by id or name."""
    return mission_public(service.get_mission(store, mission))


@router.post("", status_code=201, response_model=MissionPublic)
def create_mission(
    body: MissionCreate, store: StoreDep, principal: WriteKey, response: Response
) -> MissionPublic:
    """Store a mission (waypoints are checked as the simulator would)."""
    row = service.create_mission(store, body, principal)
    response.headers["Location"] = f"/api/v1/missions/{row.id}"
    return mission_public(row)
