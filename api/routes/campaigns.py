"""`/campaigns`: sets of studies submitted and scheduled together, with their summary."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from api.deps import CampaignId, OwnedCampaign, ReadKey, StoreDep, WriteKey
from api.schemas.campaigns import CampaignCreate, CampaignPublic, CampaignsPublic, CampaignSummary
from api.service import campaigns as service

router = APIRouter(prefix="/campaigns", tags=["campaigns"])


@router.post("", status_code=201, response_model=CampaignPublic)
def create_campaign(
    body: CampaignCreate, store: StoreDep, principal: WriteKey, response: Response
) -> CampaignPublic:
    """Submit a campaign: every study is created in one transaction and queued together."""
    campaign = service.create_campaign(store, body, principal)
    response.headers["Location"] = f"/api/v1/campaigns/{campaign.id}"
    return service.get_campaign(store, campaign.id)


@router.get("", response_model=CampaignsPublic)
def list_campaigns(
    store: StoreDep,
    principal: ReadKey,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> CampaignsPublic:
    """Campaigns, newest first."""
    rows, count = service.list_campaigns(store, limit, offset)
    return CampaignsPublic(
        data=rows,
        count=count,
        limit=limit,
        offset=offset,
        next_offset=offset + limit if offset + limit < count else None,
    )


@router.get("/{campaign_id}", response_model=CampaignPublic)
def get_campaign(campaign_id: CampaignId, store: StoreDep, principal: ReadKey) -> CampaignPublic:
    """A campaign and the status of its studies."""
    return service.get_campaign(store, campaign_id)


@router.get("/{campaign_id}/summary", response_model=CampaignSummary)
def campaign_summary(campaign_id: CampaignId, store: StoreDep, principal: ReadKey) -> CampaignSummary:
    """Best cost per algorithm and case (paper Table 4), seconds per evaluation and overhead (Table 5)."""
    return service.summary(store, campaign_id)


@router.post("/{campaign_id}/pause", response_model=CampaignPublic)
def pause_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Pause every queued or running study of the campaign."""
    return service.transition(store, campaign, "pause")


@router.post("/{campaign_id}/resume", response_model=CampaignPublic)
def resume_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Resume every paused study of the campaign."""
    return service.transition(store, campaign, "resume")


@router.post("/{campaign_id}/cancel", response_model=CampaignPublic)
def cancel_campaign(campaign: OwnedCampaign, store: StoreDep) -> CampaignPublic:
    """Cancel every unfinished study of the campaign (finished ones keep their results)."""
    return service.transition(store, campaign, "cancel")
