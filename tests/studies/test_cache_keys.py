"""Which scenarios are deterministic, and the cache's keys and plans (pure, no database)."""

from __future__ import annotations

import numpy as np
import pytest

from services.studies.cache import EvaluationCache, deterministic, seed_matters
from sim.engine import evaluate
from sim.params import Scenario


def _scenario(enabled: bool, seed_mode: str = "per_evaluation") -> dict:
    d = Scenario.default("training_composite", turbulence=enabled).to_dict()
    d["turbulence"]["seed_mode"] = seed_mode
    return d


@pytest.mark.parametrize(
    ("enabled", "seed_mode", "seeding", "matters", "expected"),
    [
        (False, "per_evaluation", "common", False, True),
        (False, "per_evaluation", "per_trial", False, True),
        (True, "fixed", "per_trial", False, True),
        (True, "per_evaluation", "common", True, True),
        (True, "per_evaluation", "per_trial", True, False),
    ],
)
def test_deterministic_scenarios(
    enabled: bool, seed_mode: str, seeding: str, matters: bool, expected: bool
) -> None:
    sc = _scenario(enabled, seed_mode)
    assert seed_matters(sc) is matters
    assert deterministic(sc, seeding) is expected


def test_the_seed_is_ignored_exactly_where_the_simulator_ignores_it() -> None:
    # The independent truth: fly the same gains with two seeds on each kind of scenario.
    from sim.gains import named_gains

    g = np.array([named_gains("manual")])
    for enabled, mode in [(False, "per_evaluation"), (True, "fixed"), (True, "per_evaluation")]:
        sc = Scenario.from_dict(_scenario(enabled, mode))
        a, b = evaluate(g, sc, [1]), evaluate(g, sc, [2])
        assert (a[0].cost == b[0].cost) is not seed_matters(sc.to_dict())


def test_keys_are_exact_bytes_and_plans_follow_the_first_of_a_batch() -> None:
    cache = EvaluationCache("k", seed_matters=True)
    x = [0.1] * 15
    y = list(x)
    y[3] = np.nextafter(0.1, 1.0)  # one ulp apart: another evaluation
    cache.add(x, 5, 42)
    cache.add(x, 5, 43)  # the first stays
    assert cache.get(x, 5) == 42 and cache.get(y, 5) is None and cache.get(x, 6) is None
    plan = cache.plan([(y, 5), (x, 5), (y, 5), (x, 6), (y, 5)])
    assert plan.hits == {1: 42} and plan.follows == {2: 0, 4: 0}
    loose = EvaluationCache("k", seed_matters=False)
    loose.fill([(7, x, 1)])
    assert loose.get(x, 999) == 7
