"""GA, PSO and GWO update rules against their defining equations and invariants."""

from __future__ import annotations

import numpy as np

from services.optimizers import _swarm


def test_proportionate_selection_probabilities() -> None:
    p = _swarm.proportionate_probabilities(np.array([1.0, 2.0, 3.0, np.inf]))
    # F = J_worst - J + eps with eps = 1% of the spread 2: (2.02, 1.02, 0.02, 0)
    assert np.allclose(p, np.array([2.02, 1.02, 0.02, 0.0]) / 3.06)
    assert np.allclose(_swarm.proportionate_probabilities(np.full(3, np.inf)), 1 / 3)


def test_arithmetic_crossover_is_a_convex_combination() -> None:
    rng = np.random.default_rng(0)
    p1, p2 = rng.random((50, 4)), rng.random((50, 4))
    c1, c2 = _swarm.crossover(p1, p2, 1.0, "arithmetic", rng)
    assert np.allclose(c1 + c2, p1 + p2)  # lam p1 + (1-lam) p2 and its mirror (Eq. 19)
    lam = (c1 - p2)[:, 0] / (p1 - p2)[:, 0]
    assert np.allclose((c1 - p2), lam[:, None] * (p1 - p2)) and np.all((lam >= 0) & (lam <= 1))


def test_single_point_crossover_swaps_tails() -> None:
    rng = np.random.default_rng(1)
    p1, p2 = np.zeros((20, 6)), np.ones((20, 6))
    c1, c2 = _swarm.crossover(p1, p2, 1.0, "single_point", rng)
    assert np.all(np.diff(c1, axis=1) >= 0) and np.all(c1 + c2 == 1)
    assert np.all((c1[:, 0] == 0) & (c1[:, -1] == 1))


def test_gaussian_mutation_scale_relative_to_range() -> None:
    rng = np.random.default_rng(2)
    x = np.full((20000, 3), 0.5)
    m = _swarm.mutate(x, 1.0, 0.05, "gaussian", rng)
    assert abs(m.std() - 0.05) < 2e-3
    r = _swarm.mutate(x, 1.0, 0.05, "uniform_reset", rng)
    assert abs(r.mean() - 0.5) < 0.01 and abs(r.std() - np.sqrt(1 / 12)) < 0.01


def test_pso_step_equation_and_walls() -> None:
    rng = np.random.default_rng(3)
    x = np.array([[0.5, 0.99]])
    v = np.array([[0.0, 0.15]])
    x2, v2 = _swarm.pso_step(x, v, x.copy(), None, 0.7, 1.5, 1.5, 0.2, rng)
    # pbest = x and no gbest: v = 0.7 v (Eq. 21), then absorbing wall in coordinate 1
    assert np.allclose(x2, [[0.5, 1.0]]) and np.allclose(v2, [[0.0, 0.0]])
    z = np.zeros((1, 2))
    x3, v3 = _swarm.pso_step(z, np.full((1, 2), 5.0), z, None, 1.0, 0, 0, 0.2, rng)
    assert np.allclose(v3, 0.2) and np.allclose(x3, 0.2)  # velocity clamp


def test_gwo_step_contracts_on_leaders_when_a_is_zero() -> None:
    rng = np.random.default_rng(4)
    leaders = np.array([[0.2, 0.8], [0.2, 0.8], [0.2, 0.8]])
    X = rng.random((10, 2))
    assert np.allclose(_swarm.gwo_step(X, leaders, 0.0, rng), leaders[0])  # A = 0 -> X_j = leader
    assert _swarm.gwo_a(0, 9) == 2.0 and _swarm.gwo_a(9, 9) == 0.0 and _swarm.gwo_a(20, 9) == 0.0
