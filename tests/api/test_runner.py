"""The evaluation runner's pure aggregation and its recovery of abandoned claims."""

from __future__ import annotations

import time

import pytest

from api.runner import EvaluationRunner, aggregate
from services.store.models import TERM_NAMES, Controller, ControllerEvaluation


def _evaluation(cost: float, power: float, reached: int, abort: str | None = None) -> dict:
    terms = {t: cost / len(TERM_NAMES) for t in TERM_NAMES}
    metrics = {"mission_time_s": 60.0, "mean_power_w": power, "waypoints_reached": reached, "n_waypoints": 8}
    return {"cost": cost, "terms": terms, "raw": {"power": power}, "metrics": metrics,
            "abort_reason": abort, "wall_time_s": 0.5}  # fmt: skip


def test_aggregate_is_the_mean_over_seeds() -> None:
    cols = aggregate([_evaluation(100.0, 400.0, 8), _evaluation(200.0, 500.0, 7, "crash")])
    assert cols["cost"] == 150.0
    assert cols["power"] == pytest.approx(150.0 / len(TERM_NAMES))
    assert sum(cols[t] for t in TERM_NAMES) == pytest.approx(cols["cost"])
    assert cols["mean_power_w"] == 450.0 and cols["raw_terms"] == {"power": 450.0}
    assert cols["waypoints_reached"] == 8 and cols["n_waypoints"] == 8  # rounded counts
    assert cols["peak_power_w"] is None  # absent from every seed
    assert cols["abort_reason"] == "crash" and cols["eval_wall_time_s"] == 1.0


def test_abandoned_claims_are_queued_again(store, settings) -> None:
    with store.transaction(write=True) as s:
        c = Controller(name="c", source="user", gains=[1.0] * 15)
        s.add(c)
        s.flush()
        old = ControllerEvaluation(
            controller_id=c.id, scenario={}, scenario_key="k", status="running",
            indicators={"seeds": [0], "claimed_at": time.time() - 10 * settings.batch_deadline_s},
        )  # fmt: skip
        fresh = ControllerEvaluation(
            controller_id=c.id, scenario={}, scenario_key="k", status="running",
            indicators={"seeds": [0], "claimed_at": time.time()},
        )  # fmt: skip
        s.add_all([old, fresh])
        s.flush()
        ids = (old.id, fresh.id)
    EvaluationRunner(store, settings)._requeue_stale()
    with store.transaction() as s:
        assert [s.get(ControllerEvaluation, i).status for i in ids] == ["queued", "running"]
