"""SMS-EMOA: hypervolume-based selection (Beume, Naujoks & Emmerich 2007), multi-objective.

Indicator-based counterpart of NSGA-II with the same operators and bookkeeping
(`services.optimizers._moea`), batched: each generation makes ``population`` children (the
scheduler's batch) instead of one, and the reduction removes, one at a time, the point of the
last front whose exclusive hypervolume contribution is smallest until ``population`` remain
(the steady-state rule applied repeatedly). Contributions are exact (moocore) on the last front
normalized to [0, 1] per objective, with the reference point 1.1 (so its extreme points keep a
positive contribution). Mates come from binary tournaments on (rank, contribution).
"""

from __future__ import annotations

import numpy as np

from services.optimizers._moea import EvolutionaryMO
from services.optimizers._pareto import hv_contributions, nondominated_ranks

REF_OFFSET = 1.1


def _normalized(G: np.ndarray) -> np.ndarray:
    lo, hi = G.min(axis=0), G.max(axis=0)
    return (G - lo) / np.where(hi > lo, hi - lo, 1.0)


def hv_survival(G: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SMS-EMOA survival of ``n`` rows of G float[M, k]: (kept, rank, contribution)."""
    ranks = nondominated_ranks(G)
    order = np.argsort(ranks, kind="stable")
    last = int(ranks[order[n - 1]])
    kept = np.flatnonzero(ranks < last)
    front = np.flatnonzero(ranks == last)
    ref = np.full(G.shape[1], REF_OFFSET)
    while kept.size + front.size > n:
        contrib = hv_contributions(_normalized(G[front]), ref, mutually_nondominated=True)
        front = np.delete(front, int(np.argmin(contrib)))
    idx = np.concatenate([kept, front])
    score = np.empty(idx.size)
    for r in np.unique(ranks[idx]):
        sel = ranks[idx] == r
        score[sel] = hv_contributions(_normalized(G[idx[sel]]), ref, mutually_nondominated=True)
    return idx, ranks[idx], score


class SMSEMOA(EvolutionaryMO):
    """Batched SMS-EMOA over the unit box (see module docstring)."""

    algorithm = "smsemoa"

    def _survive(self, G: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return hv_survival(G, n)
