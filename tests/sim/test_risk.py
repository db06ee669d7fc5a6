"""Risk measures (``sim.risk``) against analytic values and independent references.

CVaR is checked against its definition as an optimum (Rockafellar & Uryasev 2000:
``CVaR_a(X) = min_t t + E[(X - t)+] / (1 - a)``, the minimum taken at a breakpoint of the
piecewise-linear convex function), the quantile against ``numpy.quantile``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.risk import Risk, aggregate, cvar, risk_weights


def _rockafellar_uryasev(c: np.ndarray, alpha: float) -> float:
    return min(t + np.maximum(c - t, 0.0).mean() / (1.0 - alpha) for t in c)


def test_cvar_of_a_known_sample() -> None:
    c = np.arange(1.0, 11.0)  # 1..10
    assert cvar(c, 0.8) == pytest.approx(9.5, rel=1e-15)  # the mean of the costliest 2 of 10
    assert cvar(c, 0.9) == pytest.approx(10.0, rel=1e-15)
    assert cvar(c, 0.0) == pytest.approx(5.5, rel=1e-15)  # the mean
    # A fractional tail: 16 costs at alpha 0.9 is 1.6 scenarios: 16 and 0.6 of 15.
    c16 = np.arange(1.0, 17.0)
    assert cvar(c16, 0.9) == pytest.approx((16.0 + 0.6 * 15.0) / 1.6, rel=1e-14)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 0.75, 0.9, 0.95, 0.99])
@pytest.mark.parametrize("n", [1, 2, 7, 16, 64])
def test_cvar_is_the_rockafellar_uryasev_minimum(alpha: float, n: int) -> None:
    c = np.random.default_rng(n).gamma(2.0, 3.0, size=n)
    assert cvar(c, alpha) == pytest.approx(_rockafellar_uryasev(c, alpha), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("q", [0.0, 0.1, 0.5, 0.9, 1.0])
def test_quantile_worst_mean(q: float) -> None:
    c = np.random.default_rng(3).normal(100.0, 10.0, size=16)
    assert aggregate(c, Risk("quantile", q=q)) == float(np.quantile(c, q))
    assert aggregate(c, Risk("worst")) == float(c.max())
    assert aggregate(c, Risk("mean")) == pytest.approx(float(c.mean()), rel=1e-15)
    assert aggregate(c, Risk("mean")) == math.fsum(c.tolist()) / 16


@pytest.mark.parametrize(
    "risk",
    [Risk("mean"), Risk("worst"), Risk("cvar", alpha=0.9), Risk("cvar", alpha=0.5), Risk("quantile", q=0.3)],
)
def test_weights_sum_to_one_and_reproduce_the_aggregate(risk: Risk) -> None:
    c = np.random.default_rng(5).gamma(2.0, 3.0, size=13)
    w = risk_weights(c, risk)
    assert (w >= 0).all() and w.sum() == pytest.approx(1.0, abs=1e-12)
    assert float(w @ c) == pytest.approx(aggregate(c, risk), rel=1e-12)


def test_order_within_a_bound() -> None:
    c = np.random.default_rng(9).gamma(2.0, 3.0, size=32)
    mean, c90, worst = aggregate(c, Risk("mean")), cvar(c, 0.9), aggregate(c, Risk("worst"))
    assert mean <= c90 <= worst


def test_bad_levels_and_samples() -> None:
    with pytest.raises(ValueError, match="alpha"):
        Risk("cvar", alpha=1.0)
    with pytest.raises(ValueError, match="q"):
        Risk("quantile", q=1.5)
    with pytest.raises(ValueError, match="rule"):
        Risk("median")
    with pytest.raises(ValueError, match="costs"):
        aggregate([], Risk())
    with pytest.raises(ValueError, match="finite"):
        aggregate([1.0, math.inf], Risk())
