"""The contract suite in asynchronous mode: ask one per told result, results in random order.

Restore identity (through JSON at random points, mid-flight included), box, JSON state, and
the generational state left as it was (no ``mode`` key), for every algorithm.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hushtune.names import MULTI_OBJECTIVE_ALGORITHMS
from services.optimizers import ALGORITHMS as _ALL
from services.optimizers import make_optimizer, restore
from tests.optimizers.helpers import DIM, LOWER, UPPER, bounds, objective
from tests.optimizers.helpers import spec as gen_spec

# Asynchronous tells exist for the single-objective methods (the spec refuses the others).
ALGORITHMS = tuple(a for a in _ALL if a not in MULTI_OBJECTIVE_ALGORITHMS)

IN_FLIGHT = 12
"""More than a population of 6 (the fleet is larger than the swarm), fewer than 30."""


def spec(algo: str) -> dict:
    sp = gen_spec(algo)
    if algo in ("ga", "pso", "gwo", "cmaes"):
        sp["settings"]["population"] = 6
    return {**sp, "mode": "asynchronous"}


def run_async(
    algo: str, n: int, restore_at: set[int] = frozenset(), seed: int = 7
) -> tuple[list[bytes], dict]:
    """Ask IN_FLIGHT, then tell one random in-flight result and ask one, ``n`` times."""
    sp = spec(algo)
    opt = make_optimizer(sp, DIM, bounds(), seed)
    rng = np.random.default_rng(5)
    flight = list(opt.ask(IN_FLIGHT))
    asked = [x.tobytes() for x in flight]
    for k in range(n):
        x = flight.pop(int(rng.integers(len(flight))))
        opt.tell(x[None, :], objective(x[None, :]))
        if k in restore_at:
            opt = restore(sp, json.loads(json.dumps(opt.state(), allow_nan=False)))
        new = opt.ask(1)
        assert np.all(new >= LOWER) and np.all(new <= UPPER)
        flight += list(new)
        asked.append(new[0].tobytes())
    return asked, opt.state()


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_async_restore_identity_bit_for_bit(algo: str) -> None:
    n = 60 if algo in ("sac", "td3", "bo") else 150
    points = set(np.random.default_rng(1).choice(n, 4, replace=False).tolist())
    a, sa = run_async(algo, n)
    b, sb = run_async(algo, n, restore_at=points)
    assert a == b
    assert sa["mode"] == sb["mode"] == "asynchronous"
    assert json.loads(json.dumps(sa, allow_nan=False))


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_modes_differ_and_generational_state_has_no_mode(algo: str) -> None:
    gen = make_optimizer(gen_spec(algo), DIM, bounds(), 3)
    assert "mode" not in gen.state()
    with pytest.raises(ValueError, match="mode"):
        restore(spec(algo), gen.state())
    with pytest.raises(ValueError, match="mode"):
        make_optimizer({**gen_spec(algo), "mode": "sometimes"}, DIM, bounds(), 3)


@pytest.mark.parametrize("algo", ["ga", "pso", "gwo", "cmaes"])
def test_population_methods_learn_asynchronously(algo: str) -> None:
    """Over 300 results told one at a time, the best cost beats the initial population's best."""
    sp = spec(algo)
    opt = make_optimizer(sp, DIM, bounds(), 11)
    rng = np.random.default_rng(2)
    flight = list(opt.ask(IN_FLIGHT))
    first: list[float] = []
    for _ in range(300):
        x = flight.pop(int(rng.integers(len(flight))))
        c = objective(x[None, :])
        first.append(float(c[0]))
        opt.tell(x[None, :], c)
        flight += list(opt.ask(1))
    initial = np.nanmin(np.where(np.isfinite(first[:IN_FLIGHT]), first[:IN_FLIGHT], np.nan))
    assert opt.best_cost < 0.5 * initial, (algo, opt.best_cost, initial)


def test_steady_state_ga_replaces_only_with_better() -> None:
    """A child replaces a tournament loser only if it is better: the population's costs never rise."""
    opt = make_optimizer(spec("ga"), DIM, bounds(), 4)
    X = opt.ask(6)
    opt.tell(X, np.arange(6, dtype=float) + 1.0)
    before = np.sort(opt.cost).copy()  # type: ignore[attr-defined]
    for _ in range(40):
        x = opt.ask(1)
        opt.tell(x, np.array([100.0]))  # always worse: nothing changes
    assert np.array_equal(np.sort(opt.cost), before)  # type: ignore[attr-defined]
    x = opt.ask(1)
    opt.tell(x, np.array([0.5]))
    after = np.sort(opt.cost)  # type: ignore[attr-defined]
    assert after[0] == 0.5 and after.sum() < before.sum()
