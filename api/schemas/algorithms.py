"""Algorithm schemas: what `POST /studies` accepts as `algorithm`, and each one's settings."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from api.schemas.common import PublicModel


class AlgorithmPublic(PublicModel):
    name: str = Field(description="The value of `StudySpec.algorithm`.")
    summary: str = Field(description="What the method is, and where the paper states it.")
    population: bool = Field(description="Whether it has a `population` setting (its batch size).")
    settings: dict[str, Any] = Field(description="Its settings and their defaults (`StudySpec.settings`).")


class AlgorithmsPublic(PublicModel):
    data: list[AlgorithmPublic]
