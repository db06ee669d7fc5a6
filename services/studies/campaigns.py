"""Campaigns: sets of studies submitted in one transaction, controlled and summarised together.

A campaign is either the paper's test cases for several algorithms (``PAPER_CASES``, Section 3)
or an explicit list of specs. Its summary is paper Table 4 (best cost per case and algorithm) and
Table 5 (seconds per evaluation, with the simulation's share).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from hushtune.errors import FieldError, NotFoundError
from services.store import queries
from services.store.models import Campaign
from services.studies import service as studies
from services.studies.spec import MAX_NAME_LENGTH, Budget, StudySpec, parse_spec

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
"""Paper test cases (Section 3; ``sim/assets/gains_and_bounds.json``, ``test_cases``)."""

PAPER_SETTINGS: dict[str, dict[str, Any]] = {"gwo": {"a_schedule": "paper"}}
"""Settings of the paper cases' studies beyond the defaults: the paper's equations as written
(GWO's ``a`` reaching 0 on the last planned generation, Eq. 26; ``services.optimizers.gwo``), so
``hushtune reproduce`` and ``benchmarks/campaign.py`` stay the paper's method."""


class CampaignNotFound(NotFoundError):
    """No campaign with that id (HTTP 404)."""


def expand(
    *,
    name: str,
    studies_given: Sequence[StudySpec] = (),
    cases: Sequence[int] = (),
    algorithms: Sequence[str] = (),
    mission: str = "training_composite",
    budget: Budget | None = None,
    seed: int = 0,
) -> list[tuple[str, StudySpec]]:
    """The ``(case label, spec)`` of every study of a campaign: the given specs, or cases x algorithms.

    ``budget`` replaces each paper case's own budget (6000 evaluations, or 14 h) so that a
    campaign can be small.

    Raises:
        FieldError: naming ``name`` when a derived study name (``<name>-case<n>-<algorithm>``) would
            be longer than a study name may be, or the campaign's own field a case spec refuses.
    """
    if studies_given:
        return [(f"study-{i + 1}", spec) for i, spec in enumerate(studies_given)]
    longest = max((len(f"-case{case}-{algo}") for case in cases for algo in algorithms), default=0)
    if len(name) + longest > MAX_NAME_LENGTH:
        raise FieldError(
            "name",
            f"is {len(name)} characters, but the study names derived from it (<name>-case<n>-<algorithm>) "
            f"must fit in {MAX_NAME_LENGTH}: use at most {MAX_NAME_LENGTH - longest} here",
        )
    out = []
    for case in cases:
        c = PAPER_CASES[case]
        for algo in algorithms:
            spec = parse_spec(
                {
                    "name": f"{name}-case{case}-{algo}",
                    "algorithm": algo,
                    "settings": dict(PAPER_SETTINGS.get(algo, {})),
                    "search_box": c["search_box"],
                    "warm_start": c["warm_start"],
                    "mission": mission,
                    "turbulence": {"enabled": c["turbulence"]},
                    "budget": budget if budget is not None else c["budget"],
                    "seed": seed,
                }
            )
            out.append((str(case), spec))
    return out


def create_campaign(
    session: Session,
    *,
    name: str,
    description: str,
    spec: dict[str, Any],
    items: Sequence[tuple[str, StudySpec]],
    owner_key_id: int | None,
    explicit: bool,
    max_unfinished: int | None = None,
    admin: bool = False,
) -> Campaign:
    """Insert a campaign and all its studies in the caller's ONE transaction (all or nothing).

    Args:
        spec: the request as stored (``labels`` is added).
        items: from :func:`expand`.
        explicit: the specs were given one by one, so an error names ``studies.<i>.<field>``.
        max_unfinished: the owner's limit on unfinished studies; every study of the campaign
            counts against it, checked once for all before anything is written.
        admin: the owner is an admin (no limit).

    Raises:
        FieldError: a study does not resolve (nothing is written).
        TooManyStudies: the campaign's studies would take the owner past ``max_unfinished``.
    """
    studies.check_study_quota(
        session, owner_key_id, requested=len(items), limit=max_unfinished, admin=admin
    )
    campaign = Campaign(
        name=name,
        description=description,
        spec={**spec, "labels": [label for label, _ in items]},
        owner_key_id=owner_key_id,
    )
    session.add(campaign)
    session.flush()
    study_labels: dict[str, str] = {}
    for i, (label, study_spec) in enumerate(items):
        study_spec = study_spec.model_copy(update={"campaign_id": campaign.id})
        try:
            study = studies.create_study(session, study_spec, owner_key_id=owner_key_id, check_settings=True)
        except FieldError as exc:
            raise exc.within(f"studies.{i}") if explicit else exc from None
        study_labels[str(study.id)] = label
    # Each study's label, keyed by its id: the summary must not label by position, or deleting one
    # study would relabel the ones after it. (A new dict, so the JSON column sees the change.)
    campaign.spec = {**campaign.spec, "study_labels": study_labels}
    session.flush()
    return campaign


def get_campaign(session: Session, campaign_id: int) -> Campaign:
    """One campaign; raises ``CampaignNotFound``."""
    row = queries.get_campaign(session, campaign_id)
    if row is None:
        raise CampaignNotFound(f"campaign {campaign_id} not found")
    return row


class NoPaperTables(NotFoundError):
    """The campaign has no stored Tables 4-7 (HTTP 404): not made by ``hushtune reproduce``, or
    its run has not finished yet."""


def stored_paper_tables(campaign: Campaign) -> dict[str, Any] | None:
    """What ``hushtune reproduce`` stored on its campaign when it finished (None otherwise).

    ``{"campaign_id", "name", "config", "results", "tables"}``, where ``tables`` is
    ``services.studies.paper_tables.build_tables(results)``: the rows the command prints.
    """
    stored = (campaign.spec or {}).get("paper_tables")
    return stored if isinstance(stored, dict) and "tables" in stored else None


def paper_tables(session: Session, campaign_id: int) -> dict[str, Any]:
    """The stored Tables 4-7 of a campaign (:func:`stored_paper_tables`).

    Raises:
        CampaignNotFound: no such campaign.
        NoPaperTables: it has none.
    """
    campaign = get_campaign(session, campaign_id)
    stored = stored_paper_tables(campaign)
    if stored is None:
        made = "reproduce" in (campaign.spec or {})
        raise NoPaperTables(
            f"campaign {campaign_id} has no paper tables: "
            + (
                "hushtune reproduce stores them when every study has finished; run the same command again"
                if made
                else "only campaigns made by hushtune reproduce have them (see its summary instead)"
            )
        )
    return stored


def transition(session: Session, campaign_id: int, action: str) -> int:
    """Pause, resume or cancel every study of a campaign that allows it.

    Studies already in a final state are left as they are (cancelling a campaign whose first
    studies completed keeps their results).

    Returns:
        How many studies changed (or already were in the asked state).

    Raises:
        InvalidTransition: no study of the campaign allows the action.
    """
    fn = studies.TRANSITIONS[action]
    applied = 0
    for row in queries.campaign_statuses(session, campaign_id):
        try:
            fn(session, row.id)
            applied += 1
        except studies.InvalidTransition:
            continue
    if not applied:
        raise studies.InvalidTransition(f"no study of campaign {campaign_id} can {action}")
    return applied


@dataclass(frozen=True)
class CaseResult:
    """One cell of paper Table 4: the best cost an algorithm reached on a case."""

    case: str
    algorithm: str
    study_id: int
    status: str
    best_cost: float | None
    evaluations_done: int


@dataclass(frozen=True)
class AlgorithmTiming:
    """Paper Table 5 for one algorithm over its studies in the campaign (seconds per evaluation).

    ``overhead`` is active wall time not spent simulating (optimizer, dispatch, database),
    meaningful with one worker; negative values are clipped to 0.
    """

    algorithm: str
    evaluations: int
    seconds_per_evaluation: float | None
    simulation_seconds_per_evaluation: float | None
    overhead_seconds_per_evaluation: float | None


@dataclass(frozen=True)
class Summary:
    """Tables 4 and 5 of a campaign."""

    campaign_id: int
    cases: list[str]
    algorithms: list[str]
    best_cost: list[CaseResult]
    timing: list[AlgorithmTiming]


def summary(session: Session, campaign_id: int) -> Summary:
    """Best cost per (case, algorithm) (Table 4) and seconds per evaluation per algorithm (Table 5).

    Raises:
        CampaignNotFound: no such campaign.
    """
    c = get_campaign(session, campaign_id)
    rows = queries.campaign_studies(session, campaign_id)
    by_id: dict[str, str] = dict((c.spec or {}).get("study_labels") or {})
    # Campaigns stored before ``study_labels`` existed only have the labels in creation order.
    labels = list((c.spec or {}).get("labels", []))
    best: list[CaseResult] = []
    acc: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0.0])
    cases: list[str] = []
    algos: list[str] = []
    for i, s in enumerate(rows):
        if by_id:
            label = by_id.get(str(s.id), f"study-{s.id}")
        else:
            label = labels[i] if i < len(labels) else f"study-{i + 1}"
        if label not in cases:
            cases.append(label)
        if s.algorithm not in algos:
            algos.append(s.algorithm)
        done = s.n_complete + s.n_failed
        best.append(CaseResult(label, s.algorithm, s.id, s.status, s.best_cost, done))
        a = acc[s.algorithm]
        a[0] += done
        a[1] += float(s.active_seconds or 0.0)
        a[2] += float(s.sim_seconds or 0.0)
    timing = []
    for algo in algos:
        n, active, simulated = acc[algo]
        spe = active / n if n else None
        sim_pe = simulated / n if n else None
        overhead = max(0.0, spe - sim_pe) if spe is not None and sim_pe is not None else None
        timing.append(AlgorithmTiming(algo, int(n), spe, sim_pe, overhead))
    return Summary(campaign_id, cases, algos, best, timing)
