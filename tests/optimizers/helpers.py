"""Helpers of the optimizer tests: fast settings, objectives, a call-sequence driver."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from services.optimizers import ALGORITHMS, make_optimizer, restore

#: Settings that keep the heavier methods quick in tests without changing their logic.
FAST: dict[str, dict[str, Any]] = {
    "bo": {"n_candidates": 300, "max_train": 64, "fit_iterations": 15},
    "sac": {"hidden": 32, "batch_size": 32},
    "td3": {"hidden": 32, "batch_size": 32},
}

DIM = 6
LOWER = np.array([-5.0, 0.0, 1e-3, -1.0, 0.0, 10.0])
UPPER = np.array([5.0, 1.0, 100.0, 3.0, 1e5, 20.0])
LOG = [False, False, True, False, True, False]


def spec(algo: str, **extra: Any) -> dict[str, Any]:
    return {"algorithm": algo, "settings": {**FAST.get(algo, {}), **extra}}


def bounds() -> dict[str, Any]:
    return {"lower": LOWER.tolist(), "upper": UPPER.tolist(), "log": LOG}


def objective(X: np.ndarray) -> np.ndarray:
    """Shifted quadratic in unit coordinates, with a failing region (inf) and one NaN."""
    U = (X - LOWER) / (UPPER - LOWER)
    c = ((U - 0.3) ** 2).sum(1)
    c = np.where(U[:, 0] > 0.9, np.inf, c)   # a crashed-flight region
    c[(U[:, 1] > 0.995)] = np.nan            # a broken evaluation
    return c


def make_ops(n_evals: int, seed: int) -> list[tuple[str, Any]]:
    """A random but fixed call sequence: asks of varied size, tells of random subsets, any order."""
    rng = np.random.default_rng(seed)
    ops: list[tuple[str, Any]] = []
    asked = 0
    outstanding: list[int] = []
    while asked < n_evals:
        n = int(rng.choice([1, 5, 30, 30, 30]))
        n = min(n, n_evals - asked)
        ops.append(("ask", n))
        outstanding += list(range(asked, asked + n))
        asked += n
        # tell a random subset in random order; the rest stays pending across the next ask
        k = len(outstanding) if rng.random() < 0.5 else int(rng.integers(1, len(outstanding) + 1))
        perm = rng.permutation(len(outstanding))
        told = [outstanding[i] for i in perm[:k]]
        outstanding = [outstanding[i] for i in sorted(perm[k:])]
        ops.append(("tell", told))
    if outstanding:
        ops.append(("tell", outstanding[::-1]))
    return ops


def run(algo: str, ops: list[tuple[str, Any]], restore_after: set[int] = frozenset(),
        seed: int = 7, warm: Any = None) -> list[np.ndarray]:
    """Execute ``ops``; after the op indices in ``restore_after`` go through JSON into a fresh object."""
    sp = spec(algo)
    opt = make_optimizer(sp, DIM, bounds(), seed, warm_start=warm)
    rows: list[np.ndarray] = []
    asked: list[np.ndarray] = []
    for k, (op, arg) in enumerate(ops):
        if op == "ask":
            X = opt.ask(arg)
            asked.append(X.copy())
            rows += list(X)
        else:
            X = np.array([rows[i] for i in arg])
            opt.tell(X, objective(X))
        if k in restore_after:
            blob = json.loads(json.dumps(opt.state(), allow_nan=False))
            opt = restore(sp, blob)
    return asked


__all__ = ["ALGORITHMS", "DIM", "FAST", "LOWER", "UPPER", "bounds", "make_ops", "objective", "run", "spec"]
