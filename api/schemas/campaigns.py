"""Campaign schemas: a set of studies submitted together, and its paper-style summary."""

from __future__ import annotations

import datetime as dt
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from api.schemas.common import Page, PublicModel
from hushtune.limits import SEED_MAX
from services.studies.spec import ALGORITHMS, Budget, Description, MissionName, Name, StudySpec

Algorithm = Literal[ALGORITHMS]  # type: ignore[valid-type]
MAX_CAMPAIGN_STUDIES = 64


class CampaignCreate(BaseModel):
    """Either the paper's test cases for several algorithms, or an explicit list of study specs.

    With `cases`, one study is made per (case, algorithm): case 1 is the wide box without warm
    start or turbulence, case 2 the bounded box warm-started from the manual gains, case 3 the same
    with turbulence (paper Section 3, Table 4). `budget` replaces each case's own budget (6000
    evaluations, or 14 h) so that a campaign can be small.
    """

    model_config = ConfigDict(extra="forbid")

    name: Name
    description: Description = ""
    algorithms: list[Algorithm] = Field(default_factory=list, max_length=len(ALGORITHMS))
    cases: list[Literal[1, 2, 3]] = Field(default_factory=list, max_length=3)
    mission: MissionName = "training_composite"
    budget: Budget | None = None
    seed: int = Field(0, ge=0, le=SEED_MAX)
    studies: list[StudySpec] = Field(default_factory=list, max_length=MAX_CAMPAIGN_STUDIES)

    @model_validator(mode="after")
    def _one_form(self) -> CampaignCreate:
        if self.studies and (self.cases or self.algorithms):
            raise ValueError("give either `studies` or `cases` with `algorithms`, not both")
        if not self.studies and not (self.cases and self.algorithms):
            raise ValueError("give `studies`, or both `cases` and `algorithms`")
        if len(set(self.algorithms)) != len(self.algorithms) or len(set(self.cases)) != len(self.cases):
            raise ValueError("`algorithms` and `cases` must not repeat")
        return self


class CampaignPublic(PublicModel):
    id: int
    name: str
    description: str
    owner_key_id: int | None
    created_at: dt.datetime
    study_ids: list[int]
    status_counts: dict[str, int]
    spec: dict


class CampaignsPublic(Page):
    data: list[CampaignPublic]


class CaseResult(PublicModel):
    """One cell of paper Table 4: the best cost an algorithm reached on a case."""

    case: str
    algorithm: str
    study_id: int
    status: str
    best_cost: float | None
    evaluations_done: int


class AlgorithmTiming(PublicModel):
    """Paper Table 5 for one algorithm, over its studies in the campaign."""

    algorithm: str
    evaluations: int
    seconds_per_evaluation: float | None = Field(description="Active wall seconds per evaluation.")
    simulation_seconds_per_evaluation: float | None = Field(
        description="Pure simulator seconds per evaluation."
    )
    overhead_seconds_per_evaluation: float | None = Field(
        description="Wall seconds per evaluation not spent simulating (optimizer, dispatch, database); "
        "meaningful with one worker, negative values clipped to 0."
    )


class CampaignSummary(PublicModel):
    campaign_id: int
    cases: list[str]
    algorithms: list[str]
    best_cost: list[CaseResult]
    timing: list[AlgorithmTiming]


class PaperTablesPublic(PublicModel):
    """Paper Tables 4-7 of a `hushtune reproduce` campaign (``services.studies.paper_tables``).

    ``tables`` holds the rows (`build_tables`: every value of ours beside the paper's, null where
    the paper has none); ``text`` is the same tables as the command prints them.
    """

    campaign_id: int
    name: str
    config: dict = Field(description="What defines the campaign: algorithms, cases, evaluations, seed.")
    tables: dict = Field(description="table4 (best costs), table5 (timing), table6/7 (unseen mission).")
    text: str = Field(description="The tables as `hushtune reproduce` prints them.")
