"""Update rules of the population methods, as plain array functions in the unit box.

No bookkeeping here: each function takes arrays and a numpy ``Generator`` and
returns new arrays. Shapes: ``N`` individuals, ``d`` coordinates.
"""

from __future__ import annotations

import numpy as np


def pso_step(x: np.ndarray, v: np.ndarray, pbest: np.ndarray, gbest: np.ndarray | None,
             inertia: float, c1: float, c2: float, v_max: float,
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One PSO move (paper Eq. 21-22) with a velocity clamp and absorbing walls.

    Args:
        x, v, pbest: float[N, d] positions, velocities, personal bests (unit box).
        gbest: float[d] global best, or None before any evaluation (social term dropped).
        inertia: chi in Eq. 21. c1, c2: cognitive and social coefficients.
        v_max: per-coordinate speed limit (unit-box lengths per iteration).

    Returns:
        (x_new, v_new). Bound handling: a coordinate that would leave [0, 1] is put on the
        wall and its velocity component is zeroed ("absorbing" walls), so particles do not
        stick outside and the swarm keeps its momentum elsewhere.
    """
    r1 = rng.random(x.shape)
    r2 = rng.random(x.shape)
    social = 0.0 if gbest is None else c2 * r2 * (gbest[None, :] - x)
    v = inertia * v + c1 * r1 * (pbest - x) + social
    v = np.clip(v, -v_max, v_max)
    x_new = x + v
    out = (x_new < 0.0) | (x_new > 1.0)
    x_new = np.clip(x_new, 0.0, 1.0)
    v = np.where(out, 0.0, v)
    return x_new, v


A_SCHEDULES = ("positive", "paper")
"""GWO's ``a`` schedules (``services.optimizers.gwo`` explains both against the paper)."""


def gwo_a(iteration: int, planned_iterations: int, schedule: str = "paper") -> float:
    """GWO's control parameter ``a`` of the generation built by update ``iteration``.

    Args:
        iteration: t, 0 for the initial population.
        planned_iterations: T, the updates the plan allows.
        schedule: ``"paper"``: ``2 (1 - t / T)``, 2 at t = 0 falling linearly to 0 at t = T, then
            0 (Eq. 26 as written); ``"positive"``: ``2 (1 - min(t, T) / (T + 1))``, the same line
            over one more step, so it ends at ``2 / (T + 1)`` and stays there: never 0.
    """
    if schedule == "positive":
        T = max(int(planned_iterations), 0)
        return 2.0 * (1.0 - min(iteration, T) / (T + 1))
    if schedule != "paper":
        raise ValueError(f"schedule must be one of {A_SCHEDULES}, got {schedule!r}")
    if planned_iterations <= 0:
        return 0.0
    return max(0.0, 2.0 * (1.0 - iteration / planned_iterations))


def gwo_step(X: np.ndarray, leaders: np.ndarray, a: float, rng: np.random.Generator) -> np.ndarray:
    """One GWO move (paper Eq. 23-26), clipped into the unit box.

    Args:
        X: float[N, d] wolves.
        leaders: float[3, d] alpha, beta, delta.
        a: control parameter (2 -> 0).

    Returns:
        float[N, d]: mean of the three guided positions X1, X2, X3.
    """
    acc = np.zeros_like(X)
    for j in range(3):
        A = 2.0 * a * rng.random(X.shape) - a
        C = 2.0 * rng.random(X.shape)
        D = np.abs(C * leaders[j][None, :] - X)
        acc += leaders[j][None, :] - A * D
    return np.clip(acc / 3.0, 0.0, 1.0)


def proportionate_probabilities(costs: np.ndarray) -> np.ndarray:
    """Fitness-proportionate selection probabilities (paper Eq. 18) for a minimization.

    The paper's fitness F = -J is negative, so it is shifted to be positive:
    ``F_i = J_worst - J_i + eps`` with J_worst the largest finite cost and ``eps`` 1 % of the
    finite spread (so the worst finite individual keeps a small chance). Failed (inf) individuals
    get F = 0; if nothing is finite the choice is uniform.
    """
    fin = np.isfinite(costs)
    if not fin.any():
        return np.full(costs.shape, 1.0 / costs.size)
    worst, best = costs[fin].max(), costs[fin].min()
    eps = 0.01 * (worst - best) if worst > best else 1.0
    F = np.where(fin, worst - np.where(fin, costs, worst) + eps, 0.0)
    return F / F.sum()


def select_parents(costs: np.ndarray, n_pairs: int, method: str, tournament_size: int,
                   rng: np.random.Generator) -> np.ndarray:
    """Indices int[n_pairs, 2] of parents by ``"proportionate"`` (Eq. 18) or ``"tournament"``."""
    N = costs.shape[0]
    if method == "proportionate":
        return rng.choice(N, size=(n_pairs, 2), p=proportionate_probabilities(costs))
    entrants = rng.integers(0, N, size=(n_pairs, 2, tournament_size))
    winner = np.argmin(costs[entrants], axis=2)  # inf-safe: argmin picks a finite one if any
    return np.take_along_axis(entrants, winner[..., None], axis=2)[..., 0]


def crossover(p1: np.ndarray, p2: np.ndarray, rate: float, method: str,
              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two children per parent pair, float[P, d] each.

    ``"arithmetic"`` (Eq. 19): c1 = lam p1 + (1 - lam) p2, c2 = (1 - lam) p1 + lam p2, lam ~ U[0, 1]
    per pair; ``"single_point"``: swap the tails after a random cut. Pairs that do not cross
    (probability 1 - rate) are copied.
    """
    P, d = p1.shape
    # Shapes as tuples: the same draws as a bare P, and numpy's stubs then type an array.
    do = rng.random((P,)) < rate
    if method == "arithmetic":
        lam = rng.random((P,))[:, None]
        c1 = lam * p1 + (1.0 - lam) * p2
        c2 = (1.0 - lam) * p1 + lam * p2
    else:
        cut = rng.integers(1, d, size=(P,)) if d > 1 else np.ones(P, np.int64)
        tail = np.arange(d)[None, :] >= cut[:, None]
        c1 = np.where(tail, p2, p1)
        c2 = np.where(tail, p1, p2)
    return np.where(do[:, None], c1, p1), np.where(do[:, None], c2, p2)


def mutate(children: np.ndarray, rate: float, scale: float, method: str,
           rng: np.random.Generator) -> np.ndarray:
    """Per-gene mutation with probability ``rate``, clipped to the unit box.

    ``"gaussian"`` (Eq. 20): add sigma_k xi_k with sigma_k = ``scale`` times the gene's range
    (the range is 1 in the unit box); ``"uniform_reset"``: redraw the gene uniformly.
    """
    hit = rng.random(children.shape) < rate
    if method == "gaussian":
        new = children + scale * rng.standard_normal(children.shape)
    else:
        new = rng.random(children.shape)
    return np.clip(np.where(hit, new, children), 0.0, 1.0)
