"""Pareto arithmetic (`services.optimizers._pareto`) against moocore, pymoo and invariants."""

from __future__ import annotations

import itertools

import moocore
import numpy as np
import pytest

from services.optimizers._pareto import (
    crowding_distance,
    finite_objectives,
    hv_contributions,
    hypervolume,
    knee_point,
    nondominated_mask,
    nondominated_ranks,
)


def _front(n: int, k: int, seed: int) -> np.ndarray:
    """n points on the positive unit sphere (mutually non-dominated), plus dominated noise."""
    rng = np.random.default_rng(seed)
    P = np.abs(rng.standard_normal((n, k)))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    return np.concatenate([P, P[: n // 3] + rng.random((n // 3, k)) * 0.3])


@pytest.mark.parametrize(("k", "seed"), list(itertools.product([2, 3, 4], range(4))))
def test_hypervolume_equals_moocore_on_fixed_fronts(k: int, seed: int) -> None:
    F = _front(60, k, seed)
    ref = np.full(k, 1.1)
    assert hypervolume(F, ref) == pytest.approx(float(moocore.hypervolume(F, ref=ref)), rel=1e-12, abs=1e-15)


def test_hypervolume_analytic_cases() -> None:
    # one point: the box to the reference point; two points in 2-D: union of two boxes
    assert hypervolume(np.array([[0.25, 0.5, 0.0]]), np.ones(3)) == pytest.approx(0.75 * 0.5 * 1.0)
    assert hypervolume(np.array([[0.0, 0.5], [0.5, 0.0]]), np.ones(2)) == pytest.approx(0.75)
    # points at or beyond the reference add nothing; duplicates add nothing
    assert hypervolume(np.array([[1.0, 0.0], [2.0, -1.0]]), np.ones(2)) == 0.0
    assert hypervolume(np.array([[0.5, 0.5]] * 3), np.ones(2)) == pytest.approx(0.25)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_contributions_are_hypervolume_lost_by_removal(k: int) -> None:
    F = _front(25, k, 7) if k > 1 else np.array([[0.3], [0.1], [0.5], [0.1 + 1e-9]])
    ref = np.full(k, 1.2)
    total = hypervolume(F, ref)
    brute = np.array([total - hypervolume(np.delete(F, i, axis=0), ref) for i in range(len(F))])
    assert np.allclose(hv_contributions(F, ref), brute, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_ranks_equal_pymoo_non_dominated_sorting(seed: int) -> None:
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rng = np.random.default_rng(seed)
    F = np.round(rng.random((150, 3)), 1)  # many ties and duplicates
    ours = nondominated_ranks(F)
    fronts = NonDominatedSorting().do(F)
    ref = np.empty(len(F), dtype=int)
    for r, idx in enumerate(fronts):
        ref[idx] = r
    assert np.array_equal(ours, ref)
    assert np.array_equal(nondominated_mask(F), ours == 0)


def test_large_mask_equals_small_path() -> None:
    rng = np.random.default_rng(1)
    F = np.round(rng.random((2000, 3)), 2)
    F[5] = F[6]  # a duplicate pair
    big = nondominated_mask(F)
    ranks = nondominated_ranks(F)
    assert np.array_equal(big, ranks == 0)


def test_crowding_equals_pymoo() -> None:
    from pymoo.operators.survival.rank_and_crowding.metrics import calc_crowding_distance

    F = _front(40, 3, 2)[:40]
    ours = crowding_distance(F)
    ref = calc_crowding_distance(F)
    fin = np.isfinite(ref)
    assert np.array_equal(np.isfinite(ours), fin)
    # pymoo averages over objectives (divides by k); NSGA-II's paper sums
    assert np.allclose(ours[fin], 3 * ref[fin])


def test_finite_objectives_and_knee() -> None:
    F = np.array([[1.0, np.inf], [2.0, 3.0], [np.nan, 5.0]])
    G = finite_objectives(F)
    assert np.isfinite(G).all() and G[0, 1] > 5.0 and G[2, 0] > 2.0
    front = np.array([[0.0, 1.0], [0.1, 0.2], [0.5, 0.1], [1.0, 0.0]])
    assert knee_point(front) == 1
