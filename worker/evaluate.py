"""The thin evaluation payload shared by the Celery task and the local pool.

JSON in (scenario dict, gains, seeds), JSON out (``Evaluation.to_dict()`` per
candidate, in order). Both executors call this one function, so they return
identical results for identical input. It holds no database handle.

Fault injection (tests only): when ``HUSHTUNE_FAULT_FAIL_SEEDS`` lists
comma-separated seeds, a candidate with one of those seeds raises
``InjectedFault`` instead of being simulated, so the retry-then-fail path can be
exercised with the real simulator for every other candidate. Unset, it has no
effect.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from typing import Any

FAULT_ENV = "HUSHTUNE_FAULT_FAIL_SEEDS"


class InjectedFault(RuntimeError):
    """Raised for a candidate whose seed is listed in ``HUSHTUNE_FAULT_FAIL_SEEDS``."""


def pin_threads(n: int = 1) -> None:
    """Pin numba and BLAS thread pools before they are first used.

    Each worker process evaluates one batch on one core; parallelism comes from
    running one process per core, so nested thread pools would only oversubscribe.
    """
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(n))


@lru_cache(maxsize=16)
def _scenario(canonical: str) -> Any:
    from sim.params import Scenario

    return Scenario.from_dict(json.loads(canonical))


def _injected_failures() -> set[int]:
    raw = os.environ.get(FAULT_ENV, "").strip()
    return {int(s) for s in raw.split(",") if s.strip()} if raw else set()


def evaluate_payload(
    scenario: dict[str, Any], gains: list[list[float]], seeds: list[int]
) -> list[dict[str, Any]]:
    """Simulate a batch: ``sim.engine.evaluate`` on JSON input, JSON output.

    Args:
        scenario: ``Scenario.to_dict()``.
        gains: B lists of 15 gains.
        seeds: B seeds.

    Returns:
        ``Evaluation.to_dict()`` per candidate, in input order.

    Raises:
        ValueError: mismatched lengths (or what ``sim.engine.evaluate`` raises).
        InjectedFault: fault injection only (see the module docstring).
    """
    import numpy as np

    from sim.engine import evaluate

    if len(gains) != len(seeds):
        raise ValueError(f"gains and seeds must have the same length, got {len(gains)} and {len(seeds)}")
    failing = _injected_failures()
    if failing and any(int(s) in failing for s in seeds):
        bad = [int(s) for s in seeds if int(s) in failing]
        raise InjectedFault(f"injected fault for seed(s) {bad}")
    scen = _scenario(json.dumps(scenario, sort_keys=True))
    results = evaluate(np.asarray(gains, dtype=np.float64), scen, np.asarray(seeds, dtype=np.int64))
    return [r.to_dict() for r in results]
