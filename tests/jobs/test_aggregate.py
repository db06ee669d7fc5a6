"""The mean over seeds an evaluation reports (moved from the old API runner's tests)."""

from __future__ import annotations

import pytest

from hushtune.names import TERM_NAMES
from services.jobs.aggregate import aggregate, mean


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


def test_one_seed_is_its_own_mean_and_none_is_refused() -> None:
    one = _evaluation(123.25, 410.0, 5)
    cols = aggregate([one])
    assert cols["cost"] == 123.25 and cols["mean_power_w"] == 410.0 and cols["abort_reason"] is None
    with pytest.raises(ValueError, match="evaluations"):
        aggregate([])


def test_mean_skips_missing_values() -> None:
    assert mean([1.0, None, 3.0]) == 2.0
    assert mean([None]) is None
