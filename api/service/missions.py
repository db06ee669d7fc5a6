"""Mission service functions."""

from __future__ import annotations

from sqlalchemy import func, select

from api.deps import Principal
from api.errors import Conflict, NotFound
from api.schemas.missions import MissionCreate
from services.store.db import Store
from services.store.models import Mission


def list_missions(store: Store, limit: int, offset: int) -> tuple[list[Mission], int]:
    with store.transaction() as session:
        count = session.scalar(select(func.count()).select_from(Mission)) or 0
        rows = list(session.scalars(select(Mission).order_by(Mission.id).limit(limit).offset(offset)))
    return rows, int(count)


def get_mission(store: Store, ref: str) -> Mission:
    """A mission by id (digits) or name.

    Raises:
        NotFound: no such mission.
    """
    with store.transaction() as session:
        if ref.isdigit() and len(ref) < 12:
            row = session.get(Mission, int(ref))
        else:
            row = session.scalar(select(Mission).where(Mission.name == ref))
    if row is None:
        raise NotFound(f"mission {ref!r} not found")
    return row


def create_mission(store: Store, body: MissionCreate, owner: Principal) -> Mission:
    """Store a new mission (names are unique and cannot shadow the packaged ones).

    Raises:
        Conflict: the name is taken.
    """
    with store.transaction(write=True) as session:
        if session.scalar(select(Mission.id).where(Mission.name == body.name)) is not None:
            raise Conflict(f"a mission named {body.name!r} exists", field="name")
        row = Mission(
            name=body.name,
            description=body.description,
            waypoints=[w.model_dump() for w in body.waypoints],
            builtin=False,
            owner_key_id=owner.key_id,
        )
        session.add(row)
        session.flush()
        return row
