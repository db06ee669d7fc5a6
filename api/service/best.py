"""The best controller of a study beside its baseline (paper Table 6: terms and % change).

The baseline is the study's warm start (the manual gains when it had none), flown on the study's
own scenario with the best trial's seed. It is taken from the study itself when the optimizer
evaluated the warm start as a trial (it usually does, first), else simulated once and kept in a
small in-process cache (the simulator is deterministic, so the cache can never be stale).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from typing import Any

from sqlalchemy import select

from api.errors import Conflict, NotFound
from api.gains import to_named
from api.schemas.studies import BestPublic, TermComparison
from services.store.db import Store
from services.store.models import METRIC_NAMES, TERM_NAMES, Study, Trial

_CACHE: OrderedDict[tuple[str, tuple[float, ...], int], dict[str, Any]] = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 256


def _pct(best: float | None, base: float | None) -> float | None:
    if best is None or base is None or base == 0 or not math.isfinite(base):
        return None
    return 100.0 * (best - base) / abs(base)


def _simulate(scenario: dict[str, Any], scenario_key: str, gains: list[float], seed: int) -> dict[str, Any]:
    """`Evaluation.to_dict()` of one flight, cached by (scenario, gains, seed)."""
    key = (scenario_key, tuple(float(g) for g in gains), int(seed))
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    import numpy as np

    from sim.engine import evaluate
    from sim.params import Scenario

    result = evaluate(np.asarray([gains], dtype=float), Scenario.from_dict(scenario), np.asarray([seed]))[0]
    data = result.to_dict()
    with _CACHE_LOCK:
        _CACHE[key] = data
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return data


def best_of_study(store: Store, study_id: int) -> BestPublic:
    """The best trial of a study and its cost decomposition against the baseline.

    Raises:
        NotFound: no such study.
        Conflict: the study has no completed trial yet.
    """
    from sim.gains import named_gains

    with store.transaction() as session:
        study = session.get(Study, study_id)
        if study is None:
            raise NotFound(f"study {study_id} not found")
        best = session.get(Trial, study.best_trial_id) if study.best_trial_id is not None else None
        if best is None:
            best = session.scalar(
                select(Trial)
                .where(Trial.study_id == study_id, Trial.status == "complete", Trial.cost.is_not(None))
                .order_by(Trial.cost.asc(), Trial.number.asc())
                .limit(1)
            )
        if best is None:
            raise Conflict(f"study {study_id} has no completed trial yet")
        kind = "warm_start" if study.warm_start_gains is not None else "manual"
        base_gains = (
            [float(g) for g in study.warm_start_gains]
            if study.warm_start_gains is not None
            else [float(g) for g in named_gains("manual")]
        )
        # The warm start flown by the study itself, on the same seed as the best trial.
        candidates = session.scalars(
            select(Trial)
            .where(Trial.study_id == study_id, Trial.status == "complete", Trial.seed == best.seed)
            .order_by(Trial.number.asc())
            .limit(64)
        ).all()
    base_row: dict[str, Any] | None = None
    for t in candidates:
        if len(t.gains) == len(base_gains) and all(
            math.isclose(a, b, rel_tol=0, abs_tol=1e-12) for a, b in zip(t.gains, base_gains, strict=True)
        ):
            base_row = {
                "cost": t.cost,
                "terms": {k: getattr(t, k) for k in TERM_NAMES},
                "metrics": {k: getattr(t, k) for k in METRIC_NAMES},
            }
            break
    if base_row is None:
        data = _simulate(study.scenario, study.scenario_key, base_gains, best.seed)
        base_row = {"cost": data["cost"], "terms": data["terms"], "metrics": data["metrics"]}
    terms = [
        TermComparison(
            term=k,
            best=getattr(best, k),
            baseline=base_row["terms"].get(k),
            change_pct=_pct(getattr(best, k), base_row["terms"].get(k)),
        )
        for k in TERM_NAMES
    ]
    terms.append(
        TermComparison(
            term="total",
            best=best.cost,
            baseline=base_row["cost"],
            change_pct=_pct(best.cost, base_row["cost"]),
        )
    )
    metrics = [
        TermComparison(
            term=k,
            best=_num(getattr(best, k)),
            baseline=_num(base_row["metrics"].get(k)),
            change_pct=_pct(_num(getattr(best, k)), _num(base_row["metrics"].get(k))),
        )
        for k in METRIC_NAMES
    ]
    return BestPublic(
        study_id=study_id,
        trial_id=best.id,
        trial_number=best.number,
        cost=float(best.cost),
        gains=to_named(best.gains),
        controller_id=study.best_controller_id,
        baseline=kind,
        baseline_gains=to_named(base_gains),
        baseline_cost=base_row["cost"],
        terms=terms,
        metrics=metrics,
    )


def _num(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None
