"""The incremental convergence cache against a brute-force best-so-far, as trials finish out of order."""

from __future__ import annotations

import math

import numpy as np
from sqlalchemy import update

from services.store.db import Store
from services.store.models import Study, Trial
from services.studies.convergence import convergence
from services.studies.service import create_study
from tests.api.helpers import add_trials


def _brute(
    costs: list[float | None], statuses: list[str], elapsed: list[float], x: str
) -> list[tuple[float, float]]:
    # The improvements in evaluation order, for both x; against wall time, at the (non-decreasing)
    # active second each improving trial finished.
    out, best, at = [], math.inf, 0.0
    for i in range(len(costs)):
        if statuses[i] == "complete" and costs[i] < best:
            best, at = costs[i], max(at, elapsed[i])
            out.append((i + 1.0 if x == "evaluations" else at, best))
    return out


def test_cache_follows_out_of_order_completion(store: Store) -> None:
    with store.transaction(write=True) as s:
        sid = create_study(s, {"name": "c", "algorithm": "random", "budget": {"max_evaluations": 100}}).id
    rng = np.random.default_rng(1)
    n = 60
    costs = [float(c) for c in rng.uniform(10, 100, n)]
    statuses = ["complete"] * n
    for i in (5, 17, 18, 40):
        statuses[i] = "pending"
    statuses[23] = "failed"
    add_trials(
        store,
        sid,
        [c if st != "pending" else None for c, st in zip(costs, statuses, strict=True)],
        statuses=statuses,
    )
    elapsed = [0.5 * (i + 1) for i in range(n)]

    def check() -> None:
        cur = [c if st != "pending" else None for c, st in zip(costs, statuses, strict=True)]
        for x in ("evaluations", "wall_time"):
            with store.transaction() as s:
                got = convergence(s, sid, x, 5000)
            want = _brute([c if c is not None else math.inf for c in cur], statuses, elapsed, x)
            pts = [(p.x, p.best_cost) for p in got.steps]
            assert pts[: len(want)] == want, x
            assert got.improvements == len(want)

    check()
    # The pending trials finish late (larger active time), two of them with new bests.
    for k, i in enumerate((40, 5, 17, 18)):
        costs[i] = 1.0 + k if i in (5, 18) else 500.0
        statuses[i] = "complete"
        elapsed[i] = 100.0 + k
        with store.transaction(write=True) as s:
            s.execute(
                update(Trial)
                .where(Trial.study_id == sid, Trial.number == i)
                .values(status="complete", cost=costs[i], elapsed_s=elapsed[i])
            )
            s.execute(update(Study).where(Study.id == sid).values(n_complete=Study.n_complete + 1))
        check()
