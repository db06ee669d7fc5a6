"""Controller schemas: named gain sets."""

from __future__ import annotations

import datetime as dt
import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from api.schemas.common import Page, PublicModel
from hushtune.names import GAIN_NAMES
from services.studies.spec import Description


def _gain(value: float) -> float:
    """One gain: finite and non-negative (each is named by its own field, ``gains.kp_pos``)."""
    if not math.isfinite(value) or value < 0:
        raise ValueError("a gain must be finite and non-negative")
    return value


class ControllerCreate(BaseModel):
    """A user's gain set: the 15 gains by name (`hushtune.names.GAIN_NAMES`), or 15 numbers in that order."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_.:-]+$")
    description: Description = ""
    gains: dict[str, Annotated[float, AfterValidator(_gain)]] | list[float] = Field(
        description="{name: value} over hushtune.names.GAIN_NAMES, or the 15 numbers in that order."
    )

    @field_validator("gains", mode="before")
    @classmethod
    def _gain_list(cls, value: object) -> object:
        # The list form becomes the named one, so both are checked (and named) by the same rules.
        if isinstance(value, list):
            if len(value) != len(GAIN_NAMES):
                raise ValueError(f"need {len(GAIN_NAMES)} numbers in the order {', '.join(GAIN_NAMES)}")
            return dict(zip(GAIN_NAMES, value, strict=True))
        return value

    @field_validator("gains")
    @classmethod
    def _gains(cls, value: dict[str, float] | list[float]) -> dict[str, float]:
        assert isinstance(value, dict)  # the list form was named by _gain_list
        missing = [n for n in GAIN_NAMES if n not in value]
        unknown = [n for n in value if n not in GAIN_NAMES]
        if unknown:
            shown = ", ".join(repr(n)[:40] for n in unknown[:5])
            raise ValueError(f"unknown gain(s) {shown}; expected {', '.join(GAIN_NAMES)}")
        if missing:
            raise ValueError(f"missing gain(s) {', '.join(missing)}")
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
    note: str = Field("", description="The owner's free-text note (`PATCH /controllers/{id}`).")


class ControllersPublic(Page):
    data: list[ControllerPublic]
