"""Trial schemas: the full record and the field-selectable row of listings."""

from __future__ import annotations

import datetime as dt
from typing import TYPE_CHECKING, Literal

from pydantic import Field

from api.schemas.common import Page, PublicModel
from hushtune import names
from services.store.queries import TRIAL_SORT_KEYS

if TYPE_CHECKING:  # mypy cannot read a Literal built at run time; the values are strings
    TrialStatus = str
    TrialSort = str
else:
    TrialStatus = Literal[tuple(names.TrialStatus)]
    """``hushtune.names.TrialStatus`` as a literal, so the OpenAPI schema lists the values inline."""
    TrialSort = Literal[TRIAL_SORT_KEYS]
    """``services.store.queries.TRIAL_SORT_KEYS``: a column, ``-`` for descending."""
ExportFormat = Literal["csv", "json"]


class TrialTimings(PublicModel):
    created_at: dt.datetime
    dispatched_at: dt.datetime | None
    completed_at: dt.datetime | None
    deadline_at: dt.datetime | None
    evaluation_s: float | None = Field(description="Wall time of the simulation itself.")
    elapsed_s: float | None = Field(description="Active study seconds when the trial finished.")


class TrialPublic(PublicModel):
    """Everything stored about one trial."""

    id: int
    study_id: int
    number: int
    generation: int
    status: TrialStatus
    seed: int
    gains: dict[str, float]
    cost: float | None
    terms: dict[str, float | None] = Field(description="Weighted contribution of each term of Eq. 17.")
    raw_terms: dict[str, float] | None = Field(description="Unweighted term values.")
    indicators: dict[str, float | int | None] = Field(
        description="Mission time, power, SWL, ... of the flight."
    )
    abort_reason: str | None
    error: str | None
    attempts: int
    worker: str | None
    cached_from: int | None = Field(
        description="A cache hit: the id of the trial (same study, same gains, scenario and seed) whose "
        "simulation this trial's result was copied from; null when it was simulated itself."
    )
    timings: TrialTimings


TRIAL_ROW_FIELDS = (
    "id",
    "number",
    "generation",
    "status",
    "seed",
    "cost",
    "gains",
    "terms",
    "indicators",
    "abort_reason",
    "error",
    "attempts",
    "worker",
    "completed_at",
    "elapsed_s",
    "cached_from",
    "evaluation_s",
)


class TrialRow(PublicModel):
    """A trial in a listing; only the fields asked for with `fields=` are present."""

    id: int | None = None
    number: int | None = None
    generation: int | None = None
    status: TrialStatus | None = None
    seed: int | None = None
    cost: float | None = None
    gains: dict[str, float] | None = None
    terms: dict[str, float | None] | None = None
    indicators: dict[str, float | int | None] | None = None
    abort_reason: str | None = Field(
        default=None, description="Why the flight stopped early (None: it did not)."
    )
    error: str | None = Field(default=None, description="Why a failed trial failed.")
    attempts: int | None = None
    worker: str | None = None
    completed_at: dt.datetime | None = None
    elapsed_s: float | None = Field(default=None, description="Active study seconds when the trial finished.")
    evaluation_s: float | None = Field(default=None, description="Wall time of the simulation itself [s].")
    cached_from: int | None = Field(
        default=None, description="The trial whose stored result this one reused (evaluation cache), or null."
    )


class TrialsPublic(Page):
    data: list[TrialRow]


class TrialCostsPublic(PublicModel):
    """Every complete trial's cost for a scatter, downsampled server-side for large studies."""

    count: int = Field(description="Complete trials of the study.")
    downsampled: bool = Field(
        description="True when runs of consecutive trials were reduced to their cheapest and costliest."
    )
    number: list[int] = Field(description="Trial numbers, increasing.")
    cost: list[float]
    elapsed_s: list[float | None] = Field(description="Active study seconds when each trial finished.")
    abort_reason: list[str | None] = Field(
        description="Why each flight stopped early (None: it did not); aborted flights carry a penalty cost."
    )


class ImportancePublic(PublicModel):
    """One gain's share of the variance of the (transformed) cost."""

    gain: str
    importance: float = Field(description="Share of the explained variance; the 15 sum to 1 (0 when none).")
    first_order: float = Field(description="Share of the total variance this gain alone explains (0..1).")


class ImportancesPublic(PublicModel):
    """Gain importances of a study (``services.studies.importance``)."""

    method: str = Field(description="How the importances were computed.")
    scale: str = Field(description="Transform of the cost before the decomposition: log or linear.")
    trials_used: int
    trials_complete: int
    bins: int
    explained: float = Field(description="Sum of the first-order shares: how much the gains explain alone.")
    data: list[ImportancePublic] = Field(description="Every gain, most important first.")
