"""Mission schemas: validated waypoint lists."""

from __future__ import annotations

import datetime as dt

from pydantic import BaseModel, ConfigDict, Field, field_validator

from api.schemas.common import Page, PublicModel
from hushtune.names import MAX_ALTITUDE_M as Z_MAX_M
from hushtune.names import MAX_COORDINATE_M as XY_LIMIT_M
from hushtune.names import MAX_CRUISE_SPEED_M_S, MAX_WAYPOINTS
from services.studies.spec import Description


class Waypoint(BaseModel):
    """A waypoint in the world frame (metres, z up); `cruise_speed_m_s` null means the vehicle limit."""

    model_config = ConfigDict(extra="forbid")

    x: float = Field(ge=-XY_LIMIT_M, le=XY_LIMIT_M)
    y: float = Field(ge=-XY_LIMIT_M, le=XY_LIMIT_M)
    z: float = Field(ge=0.0, le=Z_MAX_M)
    cruise_speed_m_s: float | None = Field(default=None, gt=0.0, le=MAX_CRUISE_SPEED_M_S)


class MissionCreate(BaseModel):
    """A new named mission."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    description: Description = ""
    waypoints: list[Waypoint] = Field(min_length=1, max_length=MAX_WAYPOINTS)

    @field_validator("waypoints")
    @classmethod
    def _valid_mission(cls, value: list[Waypoint]) -> list[Waypoint]:
        from hushtune.errors import FieldError
        from services.studies.resolve import sim_mission

        # The simulator's own check, so the API never stores a mission the simulator refuses.
        try:
            sim_mission([wp.model_dump() for wp in value], name="new", field="waypoints")
        except FieldError as exc:
            raise ValueError(exc.reason) from None
        return value


class MissionPublic(PublicModel):
    id: int
    name: str
    description: str
    waypoints: list[Waypoint]
    builtin: bool
    owner_key_id: int | None
    created_at: dt.datetime


class MissionsPublic(Page):
    data: list[MissionPublic]
