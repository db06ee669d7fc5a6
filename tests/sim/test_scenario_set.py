"""A scenario set flown as one batch equals its scenarios flown one by one, exactly.

The truth is ``sim.engine.evaluate`` of each (scenario, seed) alone (B = 1) and ``sim.risk``
applied to those costs; the set's batched path (candidates x seeds in one kernel call per
entry) must give every per-scenario cost bit for bit and the aggregate exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.engine import evaluate
from sim.gains import named_gains
from sim.missions import Mission
from sim.params import Scenario, TurbulenceSettings
from sim.risk import Risk, aggregate
from sim.scenario_set import ScenarioSet, SetEntry, evaluate_set, scenario_seed

HOP = Mission.from_waypoints([{"x": 0.0, "y": 0.0, "z": 5.0}, {"x": 5.0, "y": 0.0, "z": 5.0}], name="hop")
GUSTY = Scenario(mission=HOP, turbulence=TurbulenceSettings(enabled=True, w20_knots=30.0))
CALM = Scenario(mission=HOP)


def _gains(n: int) -> np.ndarray:
    base = np.asarray(named_gains("manual"), dtype=np.float64)
    return base * np.random.default_rng(1).uniform(0.8, 1.2, size=(n, 15))


@pytest.mark.parametrize(
    "risk", [Risk("mean"), Risk("cvar", alpha=0.9), Risk("worst"), Risk("quantile", q=0.75)]
)
def test_sixteen_scenarios_equal_sixteen_single_evaluations(risk: Risk) -> None:
    sset = ScenarioSet((SetEntry(GUSTY, tuple(range(16))),), risk)
    g = _gains(3)
    got = evaluate_set(g, sset, [0, 0, 0])
    for i in range(3):
        singles = [evaluate(g[i][None], GUSTY, [k])[0] for k in range(16)]
        assert [r["cost"] for r in got[i]["scenarios"]] == [s.cost for s in singles]
        assert [r["terms"] for r in got[i]["scenarios"]] == [s.terms for s in singles]
        assert got[i]["cost"] == aggregate([s.cost for s in singles], risk)
        assert sum(got[i]["terms"].values()) == pytest.approx(got[i]["cost"], rel=1e-12)
        assert sum(r["weight"] for r in got[i]["scenarios"]) == pytest.approx(1.0, abs=1e-12)


def test_entries_and_common_random_numbers() -> None:
    sset = ScenarioSet((SetEntry(CALM, (0, 1)), SetEntry(GUSTY, (3, 4, 5))), Risk("mean"))
    g = _gains(2)
    got = evaluate_set(g, sset, [11, 12])
    calm = evaluate(g, CALM, [0, 0])
    for i in range(2):
        rows = got[i]["scenarios"]
        assert [(r["entry"], r["seed"]) for r in rows] == [(0, 0), (0, 1), (1, 3), (1, 4), (1, 5)]
        # The calm entry ignores its seed: flown once, the same cost for both seeds.
        assert rows[0]["cost"] == rows[1]["cost"] == calm[i].cost
        assert [r["cost"] for r in rows[2:]] == [evaluate(g[i][None], GUSTY, [k])[0].cost for k in (3, 4, 5)]
    assert sset.size == 5 and not sset.seed_matters


def test_without_common_random_numbers_each_candidate_draws_its_own_seeds() -> None:
    sset = ScenarioSet((SetEntry(GUSTY, (0, 1)),), Risk("mean"), common_random_numbers=False)
    assert sset.seed_matters
    g = np.repeat(_gains(1), 2, axis=0)
    a, b = evaluate_set(g, sset, [5, 6])
    assert [r["seed"] for r in a["scenarios"]] == [scenario_seed(5, 0, 0), scenario_seed(5, 0, 1)]
    assert a["scenarios"][0]["seed"] != b["scenarios"][0]["seed"]
    assert a["cost"] != b["cost"]
    assert evaluate_set(g[:1], sset, [5])[0]["cost"] == a["cost"]


def test_round_trip_and_key() -> None:
    sset = ScenarioSet((SetEntry(GUSTY, (1, 2), "gusty"),), Risk("cvar", alpha=0.8))
    again = ScenarioSet.from_dict(sset.to_dict())
    assert again == sset and again.key() == sset.key()
    assert ScenarioSet((SetEntry(GUSTY, (1, 3)),), Risk("cvar", alpha=0.8)).key() != sset.key()
