"""Best-so-far curves and their downsampling, against a brute-force running minimum."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from services.studies.convergence import Step, best_so_far, downsample_steps


def test_best_so_far_matches_running_minimum() -> None:
    rng = np.random.default_rng(0)
    costs = list(rng.lognormal(5, 1, 500))
    costs[7] = math.inf
    steps = best_so_far(range(1, 501), costs, range(500))
    running = np.minimum.accumulate(np.where(np.isfinite(costs), costs, np.inf))
    # Each step is a strict improvement, at the trial where the running minimum dropped.
    drops = [i for i in range(500) if i == 0 or running[i] < running[i - 1]]
    assert [s.trial_number for s in steps] == drops
    assert [s.best_cost for s in steps] == [costs[i] for i in drops]


def test_downsample_keeps_ends_and_monotonicity() -> None:
    steps = [Step(float(i), 1000.0 / (i + 1), i) for i in range(1000)]
    kept = downsample_steps(steps, 50, x_end=2000.0)
    assert len(kept) <= 50
    assert kept[0] == steps[0]
    assert kept[-2] == steps[-1] and kept[-1].x == 2000.0 and kept[-1].best_cost == steps[-1].best_cost
    xs = [s.x for s in kept]
    assert xs == sorted(xs)
    assert all(a.best_cost >= b.best_cost for a, b in itertools.pairwise(kept))
    assert downsample_steps(steps[:5], 50) == steps[:5]
    with pytest.raises(ValueError, match="points"):
        downsample_steps(steps, 1)
