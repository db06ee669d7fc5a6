"""Controllers, missions and campaigns -> public schemas."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

from api.schemas.campaigns import AlgorithmTiming, CampaignPublic, CampaignSummary, CaseResult
from api.schemas.controllers import ControllerPublic
from api.schemas.missions import MissionPublic
from services.gains import named as to_named
from services.studies.campaigns import Summary


def controller_public(c: Any) -> ControllerPublic:
    return ControllerPublic(
        id=c.id,
        name=c.name,
        description=c.description or "",
        source=c.source,
        gains=to_named(c.gains),
        study_id=c.study_id,
        trial_id=c.trial_id,
        cost=c.cost,
        owner_key_id=c.owner_key_id,
        created_at=c.created_at,
        note=c.note or "",
    )


def mission_public(m: Any) -> MissionPublic:
    return MissionPublic(
        id=m.id,
        name=m.name,
        description=m.description or "",
        waypoints=m.waypoints,
        builtin=bool(m.builtin),
        owner_key_id=m.owner_key_id,
        created_at=m.created_at,
    )


def campaign_public(c: Any, studies: Sequence[Any]) -> CampaignPublic:
    """A campaign and its studies' ``(id, status)`` rows."""
    return CampaignPublic(
        id=c.id,
        name=c.name,
        description=c.description or "",
        owner_key_id=c.owner_key_id,
        created_at=c.created_at,
        study_ids=[s.id for s in studies],
        status_counts=dict(Counter(str(s.status) for s in studies)),
        spec=c.spec or {},
    )


def summary_public(s: Summary) -> CampaignSummary:
    return CampaignSummary(
        campaign_id=s.campaign_id,
        cases=s.cases,
        algorithms=s.algorithms,
        best_cost=[CaseResult(**vars(r)) for r in s.best_cost],
        timing=[AlgorithmTiming(**vars(t)) for t in s.timing],
    )
