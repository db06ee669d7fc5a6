"""Campaign service: submit a set of studies in one transaction, list, summarise (Tables 4-5)."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from sqlalchemy import func, select

from api.deps import Principal
from api.errors import Conflict, NotFound, Unprocessable
from api.schemas.campaigns import AlgorithmTiming, CampaignCreate, CampaignPublic, CampaignSummary, CaseResult
from api.service.studies import _check_optimizer, value_error_field
from services.store.db import Store
from services.store.models import Campaign, Study
from services.studies.spec import StudySpec

# Paper test cases (Section 3; `sim/assets/gains_and_bounds.json`, `test_cases`).
PAPER_CASES: dict[int, dict[str, Any]] = {
    1: {"search_box": "wide", "warm_start": None, "turbulence": False, "budget": {"max_evaluations": 6000}},
    2: {
        "search_box": "bounded",
        "warm_start": "manual",
        "turbulence": False,
        "budget": {"max_active_seconds": 14 * 3600.0},
    },
    3: {
        "search_box": "bounded",
        "warm_start": "manual",
        "turbulence": True,
        "budget": {"max_active_seconds": 14 * 3600.0},
    },
}


def expand(body: CampaignCreate) -> list[tuple[str, StudySpec]]:
    """The (case label, spec) of every study of a campaign request."""
    if body.studies:
        return [(f"study-{i + 1}", spec) for i, spec in enumerate(body.studies)]
    out = []
    for case in body.cases:
        c = PAPER_CASES[case]
        for algo in body.algorithms:
            spec = StudySpec(
                name=f"{body.name}-case{case}-{algo}",
                algorithm=algo,
                search_box=c["search_box"],
                warm_start=c["warm_start"],
                mission=body.mission,
                turbulence={"enabled": c["turbulence"]},
                budget=body.budget if body.budget is not None else c["budget"],
                seed=body.seed,
            )
            out.append((str(case), spec))
    return out


def create_campaign(store: Store, body: CampaignCreate, owner: Principal) -> Campaign:
    """Insert a campaign and all its studies in ONE transaction (all or nothing).

    Raises:
        Unprocessable: a study spec does not resolve (the field is prefixed with its index).
    """
    from services.studies import service as studies

    items = expand(body)
    with store.transaction(write=True) as session:
        campaign = Campaign(
            name=body.name,
            description=body.description,
            spec={
                **body.model_dump(mode="json", exclude={"studies"}),
                "labels": [label for label, _ in items],
            },
            owner_key_id=owner.key_id,
        )
        session.add(campaign)
        session.flush()
        for i, (_, spec) in enumerate(items):
            spec = spec.model_copy(update={"campaign_id": campaign.id})
            try:
                study = studies.create_study(session, spec, owner_key_id=owner.key_id)
            except (ValueError, TypeError) as exc:
                field, reason = value_error_field(ValueError(str(exc)), "mission")
                prefix = f"studies.{i}." if body.studies else ""
                raise Unprocessable(reason, field=f"{prefix}{field}") from None
            try:
                _check_optimizer(spec, study.warm_start_gains)
            except Unprocessable as exc:
                exc.fields[0].field = (
                    f"studies.{i}.{exc.fields[0].field}" if body.studies else exc.fields[0].field
                )
                raise
        session.flush()
        return campaign


def _public(session: Any, c: Campaign) -> CampaignPublic:
    rows = session.execute(
        select(Study.id, Study.status).where(Study.campaign_id == c.id).order_by(Study.id)
    ).all()
    counts: dict[str, int] = defaultdict(int)
    for _, status in rows:
        counts[status] += 1
    return CampaignPublic(
        id=c.id,
        name=c.name,
        description=c.description or "",
        owner_key_id=c.owner_key_id,
        created_at=c.created_at,
        study_ids=[r.id for r in rows],
        status_counts=dict(counts),
        spec=c.spec or {},
    )


def get_campaign(store: Store, campaign_id: int) -> CampaignPublic:
    with store.transaction() as session:
        c = session.get(Campaign, campaign_id)
        if c is None:
            raise NotFound(f"campaign {campaign_id} not found")
        return _public(session, c)


def list_campaigns(store: Store, limit: int, offset: int) -> tuple[list[CampaignPublic], int]:
    with store.transaction() as session:
        count = session.scalar(select(func.count()).select_from(Campaign)) or 0
        rows = session.scalars(
            select(Campaign).order_by(Campaign.id.desc()).limit(limit).offset(offset)
        ).all()
        return [_public(session, c) for c in rows], int(count)


def summary(store: Store, campaign_id: int) -> CampaignSummary:
    """Best cost per (case, algorithm) (Table 4) and seconds per evaluation per algorithm (Table 5)."""
    with store.transaction() as session:
        c = session.get(Campaign, campaign_id)
        if c is None:
            raise NotFound(f"campaign {campaign_id} not found")
        studies = session.scalars(
            select(Study).where(Study.campaign_id == campaign_id).order_by(Study.id)
        ).all()
        labels = list((c.spec or {}).get("labels", []))
    best, timing_acc = [], defaultdict(lambda: [0, 0.0, 0.0])
    cases: list[str] = []
    algos: list[str] = []
    for i, s in enumerate(studies):
        label = labels[i] if i < len(labels) else f"study-{i + 1}"
        if label not in cases:
            cases.append(label)
        if s.algorithm not in algos:
            algos.append(s.algorithm)
        done = s.n_complete + s.n_failed
        best.append(
            CaseResult(
                case=label,
                algorithm=s.algorithm,
                study_id=s.id,
                status=s.status,
                best_cost=s.best_cost,
                evaluations_done=done,
            )
        )
        acc = timing_acc[s.algorithm]
        acc[0] += done
        acc[1] += float(s.active_seconds or 0.0)
        acc[2] += float(s.sim_seconds or 0.0)
    timing = []
    for algo in algos:
        n, active, simulated = timing_acc[algo]
        spe = active / n if n else None
        sim_pe = simulated / n if n else None
        timing.append(
            AlgorithmTiming(
                algorithm=algo,
                evaluations=n,
                seconds_per_evaluation=spe,
                simulation_seconds_per_evaluation=sim_pe,
                overhead_seconds_per_evaluation=max(0.0, spe - sim_pe)
                if spe is not None and sim_pe is not None
                else None,
            )
        )
    return CampaignSummary(
        campaign_id=campaign_id, cases=cases, algorithms=algos, best_cost=best, timing=timing
    )


def transition(store: Store, campaign: Campaign, action: str) -> CampaignPublic:
    """Pause, resume or cancel every study of a campaign that allows it, in one transaction.

    Studies already in a final state are left as they are (cancelling a campaign whose first
    studies completed keeps their results).

    Raises:
        Conflict: no study of the campaign allows the action.
    """
    from services.studies import service as studies

    fn = {"pause": studies.pause_study, "resume": studies.resume_study, "cancel": studies.cancel_study}[
        action
    ]
    with store.transaction(write=True) as session:
        ids = list(
            session.scalars(select(Study.id).where(Study.campaign_id == campaign.id).order_by(Study.id))
        )
        applied = 0
        for sid in ids:
            try:
                fn(session, sid)
                applied += 1
            except studies.InvalidTransition:
                continue
        if not applied:
            raise Conflict(f"no study of campaign {campaign.id} can {action}")
    return get_campaign(store, campaign.id)
