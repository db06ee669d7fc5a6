"""Every cost term and metric has its column, and outcomes map to columns faithfully."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import inspect

from services.store import Store
from services.store.models import METRIC_NAMES, TERM_NAMES, Controller, ControllerEvaluation, Study, Trial
from services.studies.records import complete_trial, evaluation_columns, fail_trial


def test_every_term_and_metric_has_a_column() -> None:
    for model in (Trial, ControllerEvaluation):
        columns = set(inspect(model).columns.keys())
        assert set(TERM_NAMES) <= columns and set(METRIC_NAMES) <= columns


def test_metric_names_match_a_real_evaluation() -> None:
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.missions import Mission
    from sim.params import Scenario

    scen = Scenario.default().replace(mission=Mission.from_waypoints([{"x": 0, "y": 0, "z": 5}]))
    ev = evaluate(named_gains("manual")[None, :], scen, np.array([1]))[0].to_dict()
    assert set(METRIC_NAMES) == set(ev["metrics"])
    cols = evaluation_columns(ev)
    assert cols["cost"] == ev["cost"] and cols["raw_terms"] == ev["raw"]
    assert [cols[n] for n in TERM_NAMES] == [ev["terms"][n] for n in TERM_NAMES]
    assert sum(cols[n] for n in TERM_NAMES) == pytest.approx(ev["cost"], rel=1e-12)


def _study(store: Store) -> int:
    with store.transaction(write=True) as s:
        st = Study(name="m", algorithm="random", spec={}, scenario={}, scenario_key="k", seed=0, batch_size=1)
        s.add(st)
        s.flush()
        s.add(Trial(study_id=st.id, number=0, generation=1, gains=[0.1] * 15, seed=0))
        return st.id


def test_finished_trials_are_final_and_counted_once(store: Store) -> None:
    sid = _study(store)
    ev = {
        "cost": 5.0,
        "terms": dict.fromkeys(TERM_NAMES, 5.0 / 9),
        "raw": {},
        "metrics": {},
        "wall_time_s": 0.5,
    }
    with store.transaction(write=True) as s:
        study, trial = s.get(Study, sid), s.query(Trial).one()
        assert complete_trial(s, study, trial, ev, "w1")
        assert not complete_trial(s, study, trial, {**ev, "cost": 1.0}, "w2")  # told twice: harmless
        assert not fail_trial(s, study, trial, "late error", 1e6)
    with store.transaction() as s:
        study, trial = s.get(Study, sid), s.query(Trial).one()
        assert (trial.status, trial.cost, trial.worker) == ("complete", 5.0, "w1")
        assert (study.n_complete, study.n_failed, study.best_cost) == (1, 0, 5.0)
        assert study.sim_seconds == pytest.approx(0.5)


def test_trial_numbers_are_unique_per_study(store: Store) -> None:
    from services.store import StoreError

    sid = _study(store)
    with pytest.raises(StoreError), store.transaction(write=True) as s:
        s.add(Trial(study_id=sid, number=0, generation=1, gains=[0.0] * 15, seed=0))


def test_timestamps_come_back_as_aware_utc(store: Store) -> None:
    import datetime as dt

    sid = _study(store)
    with store.transaction() as s:
        created = s.get(Study, sid).created_at  # type: ignore[union-attr]
    assert created.tzinfo is not None and created.utcoffset() == dt.timedelta(0)
    assert abs((dt.datetime.now(dt.UTC) - created).total_seconds()) < 60


def test_controller_names_are_unique(store: Store) -> None:
    from services.store import StoreError

    with store.transaction(write=True) as s:
        s.add(Controller(name="manual", source="manual", gains=[1.0] * 15))
    with pytest.raises(StoreError), store.transaction(write=True) as s:
        s.add(Controller(name="manual", source="user", gains=[2.0] * 15))
