"""Shapes shared by every resource: pagination envelope fields and links."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from services.studies.spec import Description


class PublicModel(BaseModel):
    """Base of response schemas: built from ORM rows or dicts, never with unknown keys."""

    model_config = ConfigDict(from_attributes=True, extra="forbid")


class Page(PublicModel):
    """Pagination fields of every listing (limit/offset; `next_offset` is null on the last page).

    Subclasses add `data: list[...]`.
    """

    count: int = Field(description="Number of items matching the filters.")
    limit: int
    offset: int
    next_offset: int | None = None


class Message(PublicModel):
    """A short confirmation."""

    message: str


class NotePatch(BaseModel):
    """What the owner of a study or controller may change after creating it: its note."""

    model_config = ConfigDict(extra="forbid")

    note: Description = Field(description="Free text of up to 2000 characters (tab and newlines allowed).")
