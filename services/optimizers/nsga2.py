"""NSGA-II: non-dominated sorting with crowding distance (Deb et al. 2002), multi-objective.

Not in the paper, which tunes one weighted sum (Eq. 17); with ``objectives`` a study asks for
the trade-off between, e.g., mission time, energy and noise instead. Generational (mu + mu):
the parents and offspring are sorted into fronts, whole fronts survive while they fit and the
last one is cut by crowding distance (largest first, ties in random order); mates come from
binary tournaments on (rank, crowding). Operators and defaults as pymoo's NSGA-II (population
100, SBX eta 15 with probability 0.9, polynomial mutation eta 20 at rate 1/d), see
`services.optimizers._variation`; bookkeeping in `services.optimizers._moea`. The warm start
(the manual gains) is slot 0 of the initial population.
"""

from __future__ import annotations

import numpy as np

from services.optimizers._moea import EvolutionaryMO
from services.optimizers._pareto import crowding_distance, nondominated_ranks


def rank_and_crowding(G: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray,
                                                                                np.ndarray]:
    """NSGA-II survival of ``n`` rows of G float[M, k]: (kept, rank, crowding) of the survivors."""
    ranks = nondominated_ranks(G)
    kept: list[np.ndarray] = []
    crowd: list[np.ndarray] = []
    left = n
    for r in range(int(ranks.max()) + 1 if ranks.size else 0):
        front = np.flatnonzero(ranks == r)
        cd = crowding_distance(G[front])
        if front.size > left:
            perm = rng.permutation(front.size)  # random order among equal crowding distances
            pick = perm[np.argsort(-cd[perm], kind="stable")[:left]]
            front, cd = front[pick], cd[pick]
        kept.append(front)
        crowd.append(cd)
        left -= front.size
        if left == 0:
            break
    idx = np.concatenate(kept)
    return idx, ranks[idx], np.concatenate(crowd)


class NSGA2(EvolutionaryMO):
    """NSGA-II over the unit box (see module docstring)."""

    algorithm = "nsga2"

    def _survive(self, G: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return rank_and_crowding(G, n, self.rng)
