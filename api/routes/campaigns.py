"""`/campaigns`: sets of studies submitted and scheduled together, with their summary."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from api.deps import AuthFirstRoute, CampaignId, OwnedCampaign, ReadKey, SettingsDep, StoreDep, WriteKey
from api.present.catalog import campaign_public, summary_public
from api.schemas.campaigns import (
    CampaignCreate,
    CampaignPublic,
    CampaignsPublic,
    CampaignSummary,
    PaperTablesPublic,
)
from services import catalog
from services.store import queries
from services.store.db import Store
from services.studies import campaigns
from services.studies import service as studies
from services.studies.paper_tables import format_tables

router = APIRouter(prefix="/campaigns", tags=["campaigns"], route_class=AuthFirstRoute)


def _public(store: Store, campaign_id: int) -> CampaignPublic:
    with store.transaction() as session:
        c = campaigns.get_campaign(session, campaign_id)
        return campaign_public(c, queries.campaign_statuses(session, campaign_id))


@router.post("", status_code=201, response_model=CampaignPublic)
def create_campaign(
    body: CampaignCreate, store: StoreDep, settings: SettingsDep, principal: WriteKey, response: Response
) -> CampaignPublic:
    """Submit a campaign: every study is created in one transaction and queued together.

    Every study counts against the key's limit on unfinished studies (429 if they do not all fit).
    """
    items = campaigns.expand(
        name=body.name,
        studies_given=body.studies,
        cases=body.cases,
        algorithms=body.algorithms,
        mission=body.mission,
        budget=body.budget,
        seed=body.seed,
    )
    specs = [spec for _, spec in items]
    if catalog.needs_preparation(specs):
        # Refuse an over-quota campaign before the (slow) preparation; the write below counts again.
        with store.transaction() as session:
            studies.check_study_quota(
                session,
                principal.key_id,
                requested=len(items),
                limit=settings.api_max_concurrent_studies_per_key,
                admin=principal.is_admin,
                lock=False,
            )
        catalog.prepare_warm_starts(store, specs)  # outside the write transaction
    with store.transaction(write=True) as session:
        campaign = campaigns.create_campaign(
            session,
            name=body.name,
            description=body.description,
            spec=body.model_dump(mode="json", exclude={"studies"}),
            items=items,
            owner_key_id=principal.key_id,
            explicit=bool(body.studies),
            max_unfinished=settings.api_max_concurrent_studies_per_key,
            admin=principal.is_admin,
        )
    response.headers["Location"] = f"/api/v1/campaigns/{campaign.id}"
    return _public(store, campaign.id)


@router.get("", response_model=CampaignsPublic)
def list_campaigns(
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> CampaignsPublic:
    """Campaigns, newest first."""
    with store.transaction() as session:
        rows, count = queries.list_campaigns(session, limit=limit, offset=offset)
        data = [campaign_public(c, queries.campaign_statuses(session, c.id)) for c in rows]
    return CampaignsPublic(
        data=data,
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{campaign_id}", response_model=CampaignPublic)
def get_campaign(campaign_id: CampaignId, store: StoreDep, principal: ReadKey) -> CampaignPublic:
    """A campaign and the status of its studies."""
    return _public(store, campaign_id)


@router.get("/{campaign_id}/summary", response_model=CampaignSummary)
def campaign_summary(campaign_id: CampaignId, store: StoreDep, principal: ReadKey) -> CampaignSummary:
    """Best cost per algorithm and case (paper Table 4), seconds per evaluation and overhead (Table 5)."""
    with store.transaction() as session:
        return summary_public(campaigns.summary(session, campaign_id))


@router.get("/{campaign_id}/paper-tables", response_model=PaperTablesPublic)
def campaign_paper_tables(campaign_id: CampaignId, store: StoreDep, principal: ReadKey) -> PaperTablesPublic:
    """Tables 4-7 with the paper's numbers beside ours, as `hushtune reproduce` stored and printed them.

    404 for a campaign that `hushtune reproduce` did not make, or whose studies have not all finished.
    """
    with store.transaction() as session:
        stored = campaigns.paper_tables(session, campaign_id)
    return PaperTablesPublic(
        campaign_id=campaign_id,
        name=str(stored.get("name", "")),
        config=dict(stored.get("config") or {}),
        tables=stored["tables"],
        text=format_tables(stored["tables"]),
    )


def _transition(store: Store, campaign_id: int, action: str) -> CampaignPublic:
    with store.transaction(write=True) as session:
        campaigns.transition(session, campaign_id, action)
    return _public(store, campaign_id)


@router.post("/{campaign_id}/pause", response_model=CampaignPublic)
def pause_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Pause every queued or running study of the campaign."""
    return _transition(store, campaign.id, "pause")


@router.post("/{campaign_id}/resume", response_model=CampaignPublic)
def resume_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Resume every paused study of the campaign."""
    return _transition(store, campaign.id, "resume")


@router.post("/{campaign_id}/cancel", response_model=CampaignPublic)
def cancel_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Cancel every unfinished study of the campaign (finished ones keep their results)."""
    return _transition(store, campaign.id, "cancel")
