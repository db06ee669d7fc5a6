"""Controller evaluations: create one (with its flights), and read them back as plain values.

Functions take the caller's session (one unit of work, ``Store.transaction``) and return frozen
dataclasses, never ORM rows. Creating writes the evaluation and one ``queued`` flight per seed
together, so the scheduler never sees an evaluation with missing seeds. Reads never write.

Errors: ``NotFoundError`` (no such controller or evaluation), ``FieldError`` (a request that
does not resolve, naming the field), ``TooManyEvaluations`` (the owner is at its limit).
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, insert, select
from sqlalchemy.orm import Session

from hushtune.errors import FieldError, NotFoundError, QuotaExceeded
from hushtune.limits import INT32_MAX
from hushtune.names import TERM_NAMES, EvaluationStatus
from services.store import queries as store_queries
from services.store.models import Controller, ControllerEvaluation, Flight, utcnow
from services.studies.spec import PhysicsSpec, TurbulenceSpec, WaypointSpec

MAX_SEEDS = 16
"""Most seeds one evaluation may fly."""


class TooManyEvaluations(QuotaExceeded):
    """The owner already has as many queued or running evaluations as allowed (HTTP 429)."""


@dataclass(frozen=True)
class SeedResult:
    """One finished seed of an evaluation."""

    seed: int
    cost: float
    abort_reason: str | None


@dataclass(frozen=True)
class EvaluationView:
    """A controller evaluation as stored: the mean over seeds and each seed's cost.

    ``terms`` maps every name of ``TERM_NAMES`` to its weighted mean (None until complete);
    ``waypoints_reached`` is the unrounded mean over seeds.
    """

    id: int
    controller_id: int
    status: EvaluationStatus
    mission: str
    turbulence: bool
    seeds: list[int]
    scenario_key: str
    cost: float | None
    terms: dict[str, float | None]
    mission_time_s: float | None
    mean_power_w: float | None
    mean_swl_db: float | None
    mean_spl_receivers_db: float | None
    waypoints_reached: float | None
    n_waypoints: int | None
    final_distance_m: float | None
    per_seed: list[SeedResult]
    error: str | None
    owner_key_id: int | None
    created_at: dt.datetime
    completed_at: dt.datetime | None


def _finite(v: Any) -> float | None:
    if v is None:
        return None
    x = float(v)
    return x if math.isfinite(x) else None


def evaluation_scenario(
    session: Session | None,
    mission: str | Sequence[WaypointSpec | dict[str, Any]],
    turbulence: TurbulenceSpec | dict[str, Any],
    cost_weights: dict[str, float] | None,
    physics: PhysicsSpec | dict[str, Any] | str | None = None,
    noise_objective: dict[str, Any] | str | None = None,
) -> dict[str, Any]:
    """The scenario of an evaluation, resolved by the study service's own rules.

    The REST evaluations and ``hushtune evaluate`` both come here, so they accept the same
    missions (packaged, stored when ``session`` is given, or waypoints), turbulence settings and
    cost weights as a study, with the same checks.

    Raises:
        FieldError: naming ``mission``, ``turbulence...``, ``physics...`` or ``cost_weights...``.
    """
    from services.studies.resolve import build_scenario
    from services.studies.spec import parse_spec

    stand_in = parse_spec(
        {
            "name": "evaluation",
            "algorithm": "random",
            "mission": mission if isinstance(mission, str) else list(mission),
            "turbulence": turbulence,
            "physics": physics if physics is not None else "paper",
            "cost_weights": cost_weights,
            "noise_objective": noise_objective,
            "budget": {"max_evaluations": 1},
        }
    )
    return build_scenario(stand_in, session)


def check_seeds(seeds: Sequence[int]) -> list[int]:
    """The seeds of a request, checked.

    Raises:
        FieldError: none, too many, repeated, or outside [0, 2^31 - 1] (field ``seeds``).
    """
    out = [int(s) for s in seeds]
    if not 1 <= len(out) <= MAX_SEEDS:
        raise FieldError("seeds", f"give between 1 and {MAX_SEEDS} seeds, got {len(out)}")
    for i, s in enumerate(out):
        if not 0 <= s <= INT32_MAX:
            raise FieldError(f"seeds.{i}", "must be in [0, 2^31 - 1]")
    if len(set(out)) != len(out):
        raise FieldError("seeds", "must be distinct")
    return out


def create_evaluation(
    session: Session,
    controller_id: int,
    *,
    mission: str | Sequence[WaypointSpec] = "unseen_test",
    turbulence: TurbulenceSpec | None = None,
    seeds: Sequence[int] = (0,),
    cost_weights: dict[str, float] | None = None,
    physics: PhysicsSpec | None = None,
    owner_key_id: int | None = None,
    max_unfinished: int | None = None,
    admin: bool = False,
) -> EvaluationView:
    """Queue an evaluation of a controller: the evaluation row and one flight per seed.

    Args:
        max_unfinished: most queued or running evaluations ``owner_key_id`` may have (None, or
            no owner, or ``admin``: no limit). Checked in this transaction with the key's row
            locked, so concurrent requests of one key cannot overshoot it.

    Raises:
        NotFoundError: no such controller.
        FieldError: the mission, turbulence, cost weights or seeds do not resolve.
        TooManyEvaluations: the owner is at ``max_unfinished``.
    """
    from services.studies.resolve import scenario_key

    if session.get(Controller, controller_id) is None:
        raise NotFoundError(f"controller {controller_id} not found")
    seed_list = check_seeds(seeds)
    if max_unfinished is not None and owner_key_id is not None and not admin:
        store_queries.lock_api_key(session, owner_key_id)
        active = store_queries.count_unfinished_evaluations(session, owner_key_id)
        if active + 1 > max_unfinished:
            raise TooManyEvaluations("unfinished controller evaluations", active, 1, max_unfinished)
    turbulence = turbulence or TurbulenceSpec()
    scenario = evaluation_scenario(session, mission, turbulence, cost_weights, physics)
    row = ControllerEvaluation(
        controller_id=controller_id,
        scenario=scenario,
        scenario_key=scenario_key(scenario),
        seed=seed_list[0],
        seeds=seed_list,
        mission=mission if isinstance(mission, str) else "custom",
        turbulence=bool(turbulence.enabled),
        status=EvaluationStatus.QUEUED,
        owner_key_id=owner_key_id,
    )
    session.add(row)
    session.flush()
    now = utcnow()
    session.execute(
        insert(Flight),
        [
            {"evaluation_id": row.id, "number": k, "seed": s, "status": EvaluationStatus.QUEUED,
             "attempts": 0, "created_at": now}
            for k, s in enumerate(seed_list)
        ],
    )  # fmt: skip
    return _view(session, row)


def _per_seed(session: Session, evaluation_ids: Sequence[int]) -> dict[int, list[SeedResult]]:
    rows = session.execute(
        select(Flight.evaluation_id, Flight.seed, Flight.cost, Flight.abort_reason)
        .where(Flight.evaluation_id.in_(list(evaluation_ids)), Flight.cost.is_not(None))
        .order_by(Flight.evaluation_id, Flight.number)
    ).all()
    out: dict[int, list[SeedResult]] = {}
    for r in rows:
        out.setdefault(int(r.evaluation_id), []).append(
            SeedResult(int(r.seed), float(r.cost), r.abort_reason)
        )
    return out


def _view(
    session: Session, row: ControllerEvaluation, per_seed: list[SeedResult] | None = None
) -> EvaluationView:
    if per_seed is None:
        per_seed = _per_seed(session, [row.id]).get(row.id, [])
    return EvaluationView(
        id=row.id,
        controller_id=row.controller_id,
        status=EvaluationStatus(row.status),
        mission=row.mission,
        turbulence=bool(row.turbulence),
        seeds=[int(s) for s in row.seeds],
        scenario_key=row.scenario_key,
        cost=_finite(row.cost),
        terms={t: _finite(getattr(row, t)) for t in TERM_NAMES},
        mission_time_s=_finite(row.mission_time_s),
        mean_power_w=_finite(row.mean_power_w),
        mean_swl_db=_finite(row.mean_swl_db),
        mean_spl_receivers_db=_finite(row.mean_spl_receivers_db),
        waypoints_reached=_finite(
            row.mean_waypoints_reached if row.mean_waypoints_reached is not None else row.waypoints_reached
        ),
        n_waypoints=row.n_waypoints,
        final_distance_m=_finite(row.final_distance_m),
        per_seed=per_seed,
        error=row.error,
        owner_key_id=row.owner_key_id,
        created_at=row.created_at,
        completed_at=row.completed_at,
    )


def get_row(session: Session, evaluation_id: int) -> ControllerEvaluation:
    """The evaluation row.

    Raises:
        NotFoundError: no such evaluation.
    """
    row = session.get(ControllerEvaluation, evaluation_id)
    if row is None:
        raise NotFoundError(f"evaluation {evaluation_id} not found")
    return row


def get_evaluation(session: Session, evaluation_id: int) -> EvaluationView:
    """One evaluation.

    Raises:
        NotFoundError: no such evaluation.
    """
    return _view(session, get_row(session, evaluation_id))


def list_evaluations(
    session: Session, controller_id: int, limit: int, offset: int
) -> tuple[list[EvaluationView], int]:
    """A page of a controller's evaluations, newest first, and their total count.

    Raises:
        NotFoundError: no such controller.
    """
    if session.get(Controller, controller_id) is None:
        raise NotFoundError(f"controller {controller_id} not found")
    where = ControllerEvaluation.controller_id == controller_id
    count = session.scalar(select(func.count()).select_from(ControllerEvaluation).where(where)) or 0
    rows = list(
        session.scalars(
            select(ControllerEvaluation)
            .where(where)
            .order_by(ControllerEvaluation.id.desc())
            .limit(limit)
            .offset(offset)
        )
    )
    seeds = _per_seed(session, [r.id for r in rows])
    return [_view(session, r, seeds.get(r.id, [])) for r in rows], int(count)
