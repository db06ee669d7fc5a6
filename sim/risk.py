"""Risk measures over a sample of scenario costs: mean, CVaR, worst, quantile.

Every measure here is a weighted combination of the sample, ``rho(c) = sum_i w_i c_i`` with
``w >= 0`` and ``sum w = 1``; :func:`risk_weights` returns those weights, so the same weights
also combine each scenario's cost terms into a decomposition that sums to the aggregate.

Notation: ``c`` [n] the per-scenario costs (losses: higher is worse), ``alpha`` in [0, 1) the
CVaR level, ``q`` in [0, 1] the quantile level.

- ``mean``: ``w_i = 1 / n``.
- ``worst``: all weight on the costliest scenario (the first of ties).
- ``cvar``: the mean of the costliest ``(1 - alpha)`` share of the sample (Rockafellar &
  Uryasev 2000, discrete form): with ``t = n (1 - alpha)`` scenarios in the tail, the ``floor(t)``
  costliest get ``1 / t`` each and the next one the fractional rest. ``alpha = 0`` is the mean.
- ``quantile``: numpy's default (``method="linear"``) quantile, i.e. weights ``1 - f`` and ``f``
  on the two order statistics around position ``q (n - 1)``.

Notes: the aggregate :func:`aggregate` computes the cost with the weights in sorted order (CVaR)
or directly (mean: ``math.fsum``; worst: ``max``; quantile: ``numpy.quantile``), so it is a
function of the multiset of costs and bit-identical wherever the costs are.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

RISK_RULES: tuple[str, ...] = ("mean", "cvar", "worst", "quantile")
"""The aggregates a scenario set may use."""
DEFAULT_ALPHA = 0.9
_EPS = 1e-9


@dataclass(frozen=True)
class Risk:
    """An aggregate of per-scenario costs.

    Attributes:
        rule: one of :data:`RISK_RULES`.
        alpha: CVaR level in [0, 1) (``cvar`` only).
        q: quantile level in [0, 1] (``quantile`` only).

    Raises:
        ValueError: an unknown rule, or a level out of range (naming ``alpha`` or ``q``).
    """

    rule: str = "mean"
    alpha: float = DEFAULT_ALPHA
    q: float = 0.5

    def __post_init__(self) -> None:
        if self.rule not in RISK_RULES:
            raise ValueError(f"rule: unknown aggregate {self.rule!r}; use one of {', '.join(RISK_RULES)}")
        if not (math.isfinite(self.alpha) and 0.0 <= self.alpha < 1.0):
            raise ValueError(f"alpha: must be in [0, 1), got {self.alpha!r}")
        if not (math.isfinite(self.q) and 0.0 <= self.q <= 1.0):
            raise ValueError(f"q: must be in [0, 1], got {self.q!r}")

    def to_dict(self) -> dict[str, float | str]:
        """``{"rule", "alpha"?, "q"?}``: only the level the rule reads."""
        out: dict[str, float | str] = {"rule": self.rule}
        if self.rule == "cvar":
            out["alpha"] = self.alpha
        if self.rule == "quantile":
            out["q"] = self.q
        return out

    @classmethod
    def from_dict(cls, d: dict[str, object]) -> Risk:
        """Inverse of :meth:`to_dict`."""
        return cls(rule=str(d.get("rule", "mean")), alpha=float(d.get("alpha", DEFAULT_ALPHA)),  # type: ignore[arg-type]
                   q=float(d.get("q", 0.5)))  # type: ignore[arg-type]


def _costs(costs: Sequence[float] | np.ndarray) -> np.ndarray:
    c = np.asarray(costs, dtype=np.float64).reshape(-1)
    if c.size == 0:
        raise ValueError("costs: needs at least one scenario cost")
    if not np.isfinite(c).all():
        raise ValueError("costs: must be finite")
    return c


def _descending(c: np.ndarray) -> np.ndarray:
    """Indices from the costliest to the cheapest, ties by index (a stable order)."""
    return np.lexsort((np.arange(c.size), -c))


def _cvar_tail(n: int, alpha: float) -> tuple[int, float, float]:
    """``(k, frac, t)``: the k costliest get 1/t, the next frac/t, with t = n (1 - alpha)."""
    t = n * (1.0 - alpha)
    k = math.floor(t)
    frac = t - k
    if frac < _EPS:
        frac = 0.0
    elif 1.0 - frac < _EPS:
        k, frac = k + 1, 0.0
    return min(k, n), frac, t


def risk_weights(costs: Sequence[float] | np.ndarray, risk: Risk) -> np.ndarray:
    """The weights ``w`` [n] with ``aggregate(c) = sum w_i c_i`` (module docstring).

    Raises:
        ValueError: no cost, or a cost that is not finite.
    """
    c = _costs(costs)
    n = c.size
    w = np.zeros(n)
    if risk.rule == "mean":
        w[:] = 1.0 / n
    elif risk.rule == "worst":
        w[_descending(c)[0]] = 1.0
    elif risk.rule == "cvar":
        order = _descending(c)
        k, frac, t = _cvar_tail(n, risk.alpha)
        w[order[:k]] = 1.0 / t
        if frac > 0.0 and k < n:
            w[order[k]] = frac / t
    else:
        order = np.argsort(c, kind="stable")
        pos = risk.q * (n - 1)
        lo = math.floor(pos)
        f = pos - lo
        w[order[lo]] += 1.0 - f
        if f > 0.0:
            w[order[min(lo + 1, n - 1)]] += f
    return w


def aggregate(costs: Sequence[float] | np.ndarray, risk: Risk) -> float:
    """The aggregate cost of a sample (mean, CVaR, worst or quantile; module docstring).

    Raises:
        ValueError: no cost, or a cost that is not finite.
    """
    c = _costs(costs)
    if risk.rule == "mean":
        return math.fsum(c.tolist()) / c.size
    if risk.rule == "worst":
        return float(c.max())
    if risk.rule == "quantile":
        return float(np.quantile(c, risk.q))
    order = _descending(c)
    k, frac, t = _cvar_tail(c.size, risk.alpha)
    tail = c[order[:k]].tolist()
    if frac > 0.0 and k < c.size:
        tail.append(frac * float(c[order[k]]))
    return math.fsum(tail) / t


def cvar(costs: Sequence[float] | np.ndarray, alpha: float) -> float:
    """CVaR at ``alpha`` of a sample (``aggregate`` with ``Risk("cvar", alpha)``)."""
    return aggregate(costs, Risk("cvar", alpha=alpha))
