"""Variation and mating operators of the multi-objective evolutionary methods (unit box).

Plain array functions in the manner of `services.optimizers._swarm`: arrays and a numpy
``Generator`` in, arrays out. Shapes: ``n`` pairs or individuals, ``d`` coordinates. The
operators are Deb's, with the defaults pymoo's NSGA-II uses (so that our NSGA-II can be held to
pymoo's on ZDT / DTLZ): simulated binary crossover (SBX, Deb & Agrawal 1995; eta 15,
probability 0.9, each coordinate with probability 0.5) and polynomial mutation (Deb & Goyal
1996; eta 20, each coordinate with probability 1/d), both bounded to [0, 1].
"""

from __future__ import annotations

import numpy as np


def sbx(p1: np.ndarray, p2: np.ndarray, prob: float, eta: float, rng: np.random.Generator,
        prob_var: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Bounded SBX of parent pairs float[n, d] -> two children float[n, d] each.

    A pair crosses with probability ``prob``; then each coordinate with ``prob_var`` (and
    only where the parents differ); the two children swap a coordinate with probability 0.5.
    """
    n, d = p1.shape
    pair = np.asarray(rng.random(n) < prob)
    do = pair[:, None] & (rng.random((n, d)) < prob_var) & (np.abs(p1 - p2) > 1e-14)
    u = rng.random((n, d))
    swap = rng.random((n, d)) < 0.5
    y1, y2 = np.minimum(p1, p2), np.maximum(p1, p2)
    delta = np.where(do, y2 - y1, 1.0)
    e = 1.0 / (eta + 1.0)

    def beta_q(beta: np.ndarray) -> np.ndarray:
        alpha = 2.0 - beta ** -(eta + 1.0)
        return np.where(u <= 1.0 / alpha, (u * alpha) ** e, (1.0 / (2.0 - u * alpha)) ** e)

    k1 = 0.5 * ((y1 + y2) - beta_q(1.0 + 2.0 * y1 / delta) * delta)
    k2 = 0.5 * ((y1 + y2) + beta_q(1.0 + 2.0 * (1.0 - y2) / delta) * delta)
    k1, k2 = np.clip(k1, 0.0, 1.0), np.clip(k2, 0.0, 1.0)
    k1, k2 = np.where(swap, k2, k1), np.where(swap, k1, k2)
    return np.where(do, k1, p1), np.where(do, k2, p2)


def polynomial_mutation(X: np.ndarray, rate: float, eta: float, rng: np.random.Generator) -> np.ndarray:
    """Bounded polynomial mutation of float[n, d]: each coordinate with probability ``rate``."""
    do = rng.random(X.shape) < rate
    u = rng.random(X.shape)
    e = 1.0 / (eta + 1.0)
    low = (2.0 * u + (1.0 - 2.0 * u) * (1.0 - X) ** (eta + 1.0)) ** e - 1.0
    high = 1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * X ** (eta + 1.0)) ** e
    dq = np.where(u <= 0.5, low, high)
    return np.where(do, np.clip(X + dq, 0.0, 1.0), X)


def binary_tournament(rank: np.ndarray, score: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    """int[m] winners of m binary tournaments: lower rank wins, then higher score, then a coin."""
    n = rank.shape[0]
    a, b = rng.integers(0, n, m), rng.integers(0, n, m)
    coin = rng.random(m) < 0.5
    by_score = np.where(score[a] > score[b], a, np.where(score[b] > score[a], b, np.where(coin, a, b)))
    return np.where(rank[a] < rank[b], a, np.where(rank[b] < rank[a], b, by_score))
