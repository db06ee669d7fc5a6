"""Dashboard queries against an independent computation on the same rows."""

from __future__ import annotations

import numpy as np
import pytest

from services.store import Store
from services.store.models import Study, Trial
from services.store.queries import convergence, list_studies, list_trials, study_progress


def _fill(store: Store, costs: list[float]) -> int:
    with store.transaction(write=True) as s:
        st = Study(
            name="q",
            algorithm="random",
            spec={},
            scenario={},
            scenario_key="k",
            seed=0,
            batch_size=1,
            max_evaluations=len(costs) * 2,
            n_complete=len(costs),
            active_seconds=10.0,
        )
        s.add(st)
        s.flush()
        s.add_all(
            Trial(
                study_id=st.id,
                number=i,
                generation=1,
                gains=[0.0] * 15,
                seed=0,
                status="complete",
                cost=c,
                elapsed_s=float(i),
            )
            for i, c in enumerate(costs)
        )
        return st.id


def test_convergence_is_the_running_minimum(store: Store) -> None:
    rng = np.random.default_rng(0)
    costs = list(rng.random(300) * 100)
    sid = _fill(store, costs)
    with store.transaction() as s:
        pts = convergence(s, sid, points=10_000)
        thin = convergence(s, sid, points=3)
    running = np.minimum.accumulate(costs)
    improved = [i for i in range(len(costs)) if i == 0 or costs[i] < running[i - 1]]
    assert [p["trial_number"] for p in pts] == improved
    assert [p["best_cost"] for p in pts] == [running[i] for i in improved]
    assert len(thin) == 3 and thin[0] == pts[0] and thin[-1] == pts[-1]


def test_trials_sort_filter_and_page(store: Store) -> None:
    costs = [5.0, 1.0, 3.0, 1.0, 4.0]
    sid = _fill(store, costs)
    with store.transaction() as s:
        by_cost = [t.number for t in list_trials(s, sid, sort="cost")]
        page = [t.number for t in list_trials(s, sid, limit=2, offset=1)]
        worst = [t.number for t in list_trials(s, sid, sort="cost", descending=True, limit=1)]
        with pytest.raises(ValueError, match="limit"):
            list_trials(s, sid, limit=0)
    assert by_cost == [1, 3, 2, 4, 0] and page == [1, 2] and worst == [0]


def test_study_list_and_progress(store: Store) -> None:
    sid = _fill(store, [2.0, 1.0])
    with store.transaction() as s:
        rows, total = list_studies(s, status="queued")
        assert total == 1 and rows[0].id == sid
        prog = study_progress(rows[0])
    assert prog["n_done"] == 2 and prog["fraction"] == pytest.approx(0.5)
    assert prog["evals_per_s"] == pytest.approx(0.2) and prog["eta_s"] == pytest.approx(10.0)
