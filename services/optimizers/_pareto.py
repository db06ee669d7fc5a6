"""Pareto arithmetic for minimization: dominance ranks, crowding, hypervolume, knee point.

Notation: ``F`` float[n, k] holds ``n`` objective vectors of ``k`` objectives, every one
minimized (a maximized quantity enters negated). Pure array functions, no state.

- `nondominated_ranks`: Deb's fast non-dominated sort (rank 0 = the first front), for the
  populations of NSGA-II / SMS-EMOA (a few hundred points; O(n^2 k) with numpy).
- `nondominated_mask`: the first front of a large set (a study's 100,000 trials) through
  moocore's O(n log n) filter (Kung et al.), kept exact.
- `hypervolume`: the exact dominated volume up to a reference point: our own sweep for
  k = 2, moocore (Fonseca-Paquete-Lopez-Ibanez HV3D / WFG) for k >= 3; `hv_contributions`
  the exclusive contribution of each point (SMS-EMOA's selection; moocore for k >= 2).
- `finite_objectives`: +inf (a failed evaluation) replaced per objective by a value worse than
  every finite one, so that sorting and crowding never meet inf - inf.
- `knee_point`: the front point farthest below the plane through the extreme points of the
  normalized front (Das 1999; the "maximum bulge" knee).
"""

from __future__ import annotations

import numpy as np


def finite_objectives(F: np.ndarray, penalty_gap: float = 1.0) -> np.ndarray:
    """Replace +inf/NaN per column by (largest finite) + gap * (spread or 1)."""
    F = np.asarray(F, dtype=np.float64)
    out = F.copy()
    for j in range(F.shape[1]):
        col = F[:, j]
        fin = np.isfinite(col)
        if fin.all():
            continue
        if not fin.any():
            out[:, j] = 0.0
            continue
        top = float(col[fin].max())
        spread = float(top - col[fin].min()) or 1.0
        out[~fin, j] = top + penalty_gap * spread
    return out


def dominates(F: np.ndarray) -> np.ndarray:
    """bool[n, n]: ``D[i, j]`` when row i Pareto-dominates row j (<= everywhere, < somewhere)."""
    le = (F[:, None, :] <= F[None, :, :]).all(axis=2)
    lt = (F[:, None, :] < F[None, :, :]).any(axis=2)
    return np.asarray(le & lt)


def nondominated_ranks(F: np.ndarray) -> np.ndarray:
    """int[n]: front index of every row (0 = non-dominated), by peeling fronts."""
    n = F.shape[0]
    ranks = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return ranks
    D = dominates(F)
    count = D.sum(axis=0)  # how many rows dominate each row
    r = 0
    front = np.flatnonzero(count == 0)
    while front.size:
        ranks[front] = r
        count = count - D[front].sum(axis=0)
        count[ranks >= 0] = -1
        front = np.flatnonzero(count == 0)
        r += 1
    return ranks


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """float[n]: NSGA-II crowding distance within one front (boundary points get +inf)."""
    n, k = F.shape
    if n <= 2:
        return np.full(n, np.inf)
    dist = np.zeros(n)
    for j in range(k):
        order = np.argsort(F[:, j], kind="stable")
        f = F[order, j]
        span = f[-1] - f[0]
        dist[order[0]] = dist[order[-1]] = np.inf
        if span > 0:
            dist[order[1:-1]] += (f[2:] - f[:-2]) / span
    return dist


def nondominated_mask(F: np.ndarray) -> np.ndarray:
    """bool[n]: rows of ``F`` that no other row dominates (duplicates all kept)."""
    F = np.asarray(F, dtype=np.float64)
    if F.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    if F.shape[0] <= 256:
        return np.asarray(~dominates(F).any(axis=0))
    import moocore

    return np.asarray(moocore.is_nondominated(F, keep_weakly=True), dtype=bool)


def _hv2d(F: np.ndarray, ref: np.ndarray) -> float:
    """Exact 2-D hypervolume by a sweep over f1 (points not below ``ref`` ignored)."""
    P = F[(ref > F).all(axis=1)]
    if P.shape[0] == 0:
        return 0.0
    P = P[np.lexsort((P[:, 1], P[:, 0]))]
    best = np.minimum.accumulate(P[:, 1])
    keep = np.concatenate([[True], best[1:] < best[:-1]])
    x, y = P[keep, 0], best[keep]
    widths = np.diff(np.concatenate([x, [ref[0]]]))
    return float(np.sum(widths * (ref[1] - y)))


def hypervolume(F: np.ndarray, ref: np.ndarray) -> float:
    """Exact volume dominated by the rows of ``F`` and bounded by ``ref`` float[k].

    Rows that do not strictly dominate ``ref`` add nothing. k = 1 is the length
    ``ref - min``; k = 2 our sweep; k >= 3 moocore.
    """
    F = np.asarray(F, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if F.ndim != 2 or F.shape[1] != ref.shape[0]:
        raise ValueError(f"F must have shape (n, {ref.shape[0]}), got {F.shape}")
    P = F[(ref > F).all(axis=1)]
    if P.shape[0] == 0:
        return 0.0
    if ref.shape[0] == 1:
        return float(ref[0] - P[:, 0].min())
    if ref.shape[0] == 2:
        return _hv2d(P, ref)
    import moocore

    return float(moocore.hypervolume(P, ref=ref))


def hv_contributions(F: np.ndarray, ref: np.ndarray, mutually_nondominated: bool = False) -> np.ndarray:
    """float[n]: hypervolume lost when each row alone is removed (0 for dominated rows).

    ``mutually_nondominated``: the caller knows no row dominates another (one front), so
    moocore may skip its slower exact treatment of dominated rows (same values then).
    """
    F = np.asarray(F, dtype=np.float64)
    n, k = F.shape
    if k == 1:
        out = np.zeros(n)
        if n:
            order = np.argsort(F[:, 0], kind="stable")
            second = F[order[1], 0] if n > 1 else ref[0]
            out[order[0]] = max(min(second, ref[0]) - F[order[0], 0], 0.0)
        return out
    import moocore

    return np.asarray(moocore.hv_contributions(F, ref=ref, ignore_dominated=mutually_nondominated),
                      dtype=np.float64)


def knee_point(F: np.ndarray) -> int:
    """Index of the knee of a front ``F`` float[n, k] (rows mutually non-dominated).

    The objectives are normalized to [0, 1] over the front; the knee is the point with the
    largest distance below the hyperplane sum(f) = 1 through the normalized extremes
    (equivalently the smallest sum of normalized objectives; ties: the lower index).
    """
    F = np.asarray(F, dtype=np.float64)
    if F.shape[0] == 0:
        raise ValueError("knee_point of an empty front")
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return int(np.argmin(((F - lo) / span).sum(axis=1)))
