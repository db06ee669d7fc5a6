"""Gain importances (services.studies.importance) against first-order Sobol indices known in closed form.

For independent x ~ U(0, 1): Var(a*x1) = a^2/12, Var(b*x2^2) = b^2 (1/5 - 1/9) = 4 b^2/45, and the
noise adds sigma^2; the first-order share of each term is its variance over the sum.
"""

from __future__ import annotations

import numpy as np
import pytest

from services.studies.importance import first_order_shares


def test_additive_cost_gives_the_analytic_variance_shares() -> None:
    rng = np.random.default_rng(42)
    n, a, b, sigma = 40_000, 2.0, 3.0, 0.5
    x = rng.random((n, 15))
    y = a * x[:, 0] + b * x[:, 1] ** 2 + sigma * rng.standard_normal(n)
    total = a**2 / 12 + 4 * b**2 / 45 + sigma**2
    out = first_order_shares(x, y, bins=20)
    assert out.shares[0] == pytest.approx(a**2 / 12 / total, abs=0.01)
    assert out.shares[1] == pytest.approx(4 * b**2 / 45 / total, abs=0.01)
    assert np.all(out.shares[2:] < 0.003)  # debiased: an unused gain scores about 0, not (bins-1)/n
    assert out.explained == pytest.approx(1 - sigma**2 / total, abs=0.015)
    assert out.importances.sum() == pytest.approx(1.0)
    assert out.importances[1] / out.importances[0] == pytest.approx((4 * b**2 / 45) / (a**2 / 12), rel=0.05)


def test_only_ranks_matter_and_constant_inputs_explain_nothing() -> None:
    rng = np.random.default_rng(1)
    x = rng.random((5000, 3))
    x[:, 2] = 0.7  # a gain never varied (e.g. a collapsed generation)
    y = np.sin(3 * x[:, 0]) + 0.1 * rng.standard_normal(5000)
    out = first_order_shares(x, y, bins=10)
    warped = first_order_shares(np.column_stack([np.exp(5 * x[:, 0]), x[:, 1], x[:, 2]]), y, bins=10)
    assert out.shares[0] > 0.8 and out.shares[2] == 0.0
    assert warped.shares == pytest.approx(out.shares)  # a monotone rescaling of a gain changes nothing
    flat = first_order_shares(x, np.ones(5000), bins=10)
    assert flat.explained == 0.0 and not flat.importances.any()


def test_bad_arguments_are_refused_by_name() -> None:
    x = np.zeros((10, 2))
    with pytest.raises(ValueError, match="bins"):
        first_order_shares(x, np.zeros(10), bins=1)
    with pytest.raises(ValueError, match="too few"):
        first_order_shares(x, np.zeros(10), bins=8)
    with pytest.raises(ValueError, match="x:"):
        first_order_shares(x, np.zeros(9), bins=2)
