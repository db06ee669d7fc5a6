"""Controller schemas: named gain sets."""

from __future__ import annotations

import datetime as dt
import math

from pydantic import BaseModel, ConfigDict, Field, field_validator

from api.schemas.common import Page, PublicModel
from hushtune.names import GAIN_NAMES


class ControllerCreate(BaseModel):
    """A user's gain set: all 15 gains by name (see `hushtune.names.GAIN_NAMES`)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_.:-]+$")
    description: str = Field(default="", max_length=2000)
    gains: dict[str, float]

    @field_validator("gains")
    @classmethod
    def _gains(cls, value: dict[str, float]) -> dict[str, float]:
        missing = [n for n in GAIN_NAMES if n not in value]
        unknown = [n for n in value if n not in GAIN_NAMES]
        if unknown:
            raise ValueError(f"unknown gain(s) {', '.join(unknown)}; expected {', '.join(GAIN_NAMES)}")
        if missing:
            raise ValueError(f"missing gain(s) {', '.join(missing)}")
        bad = [n for n, v in value.items() if not math.isfinite(v) or v < 0]
        if bad:
            raise ValueError(f"gains must be finite and non-negative: {', '.join(bad)}")
        return {n: float(value[n]) for n in GAIN_NAMES}


class ControllerPublic(PublicModel):
    id: int
    name: str
    description: str
    source: str = Field(description="manual | ziegler-nichols | study | user")
    gains: dict[str, float]
    study_id: int | None
    trial_id: int | None
    cost: float | None
    owner_key_id: int | None
    created_at: dt.datetime


class ControllersPublic(Page):
    data: list[ControllerPublic]
