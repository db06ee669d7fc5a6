"""Gain importances: how much of a study's cost variance each gain explains on its own.

A documented equivalent of fANOVA's main effects (Hutter et al. 2014, the method behind optuna's
importance panel), computed on the stored trials instead of a fitted forest: for each gain, the
trials are cut into ``bins`` quantile bins of that gain, and the share of the cost's variance
that lies between the bins' means is the gain's first-order share (the correlation ratio eta^2,
i.e. the first-order Sobol index Var(E[y|x_i]) / Var(y) estimated on bins). It is debiased as
epsilon^2 (Kelley 1935): a gain the cost does not depend on scores about 0, not (bins-1)/n.

Notes:
    On independent inputs the shares estimate the first-order Sobol indices, so for
    ``y = a*x1 + b*x2**2 + noise`` with ``x ~ U(0, 1)`` they are ``(a**2/12) / Var(y)`` and
    ``(4*b**2/45) / Var(y)`` (``tests/studies/test_importance.py``). An optimizer samples the gains
    it likes, not independently, so on a study the shares also carry what correlated gains share;
    interactions are not split out (fANOVA's higher-order terms), which is why ``explained`` (the
    sum of the shares) may be below 1. Importances are the shares normalised to sum to 1, as
    optuna's are.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from hushtune.errors import FieldError
from hushtune.names import GAIN_NAMES
from services.store import queries
from services.studies.service import StudyNotFound

Scale = Literal["log", "linear"]
METHOD = "first-order variance decomposition over quantile bins (epsilon^2), fANOVA main effects"


@dataclass(frozen=True)
class FirstOrder:
    """First-order variance shares of a response over each input column.

    Attributes:
        shares: (d,) share of Var(y) each column explains alone, in [0, 1].
        importances: (d,) ``shares`` normalised to sum to 1 (all 0 when nothing is explained).
        bins: bins per column asked for.
    """

    shares: NDArray[np.float64]
    importances: NDArray[np.float64]
    bins: int

    @property
    def explained(self) -> float:
        """Sum of the shares: the variance the columns explain one at a time."""
        return float(self.shares.sum())


def first_order_shares(x: NDArray[np.float64], y: NDArray[np.float64], bins: int = 16) -> FirstOrder:
    """First-order variance shares of ``y`` over each column of ``x`` on quantile bins.

    Args:
        x: (n, d) inputs (any scale: only their ranks matter).
        y: (n,) response.
        bins: quantile bins per column (ties share a bin, so a column may get fewer).

    Returns:
        The debiased shares (epsilon^2 per column, clipped at 0) and their normalisation.

    Raises:
        ValueError: shapes that do not match, fewer than 2 bins, or too few rows for the bins.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or y.shape != (x.shape[0],):
        raise ValueError(f"x: expected (n, d) rows matching y's (n,), got {x.shape} and {y.shape}")
    if bins < 2:
        raise ValueError(f"bins: need at least 2, got {bins}")
    n, d = x.shape
    if n < 2 * bins:
        raise ValueError(f"x: {n} rows are too few for {bins} bins (need {2 * bins})")
    sst = float(((y - y.mean()) ** 2).sum())
    shares = np.zeros(d)
    if sst <= 0.0:
        return FirstOrder(shares, shares.copy(), bins)
    probs = np.linspace(0.0, 1.0, bins + 1)[1:-1]
    for j in range(d):
        col = x[:, j]
        group = np.searchsorted(np.quantile(col, probs), col, side="right")
        _, group = np.unique(group, return_inverse=True)
        k = int(group.max()) + 1
        if k < 2:
            continue  # a constant gain explains nothing
        count = np.bincount(group, minlength=k)
        mean = np.bincount(group, weights=y, minlength=k) / count
        ssb = float((count * (mean - y.mean()) ** 2).sum())
        msw = (sst - ssb) / (n - k)
        shares[j] = max(0.0, (ssb - (k - 1) * msw) / sst)
    total = shares.sum()
    return FirstOrder(shares, shares / total if total > 0 else shares.copy(), bins)


@dataclass(frozen=True)
class StudyImportances:
    """Gain importances of one study: the decomposition and what it was computed on."""

    result: FirstOrder
    scale: Scale
    trials_used: int
    trials_complete: int

    def ranked(self) -> list[tuple[str, float, float]]:
        """``(gain, importance, share)`` for the 15 gains, most important first (ties: vector order)."""
        rows = zip(GAIN_NAMES, self.result.importances, self.result.shares, strict=True)
        return sorted(((g, float(i), float(s)) for g, i, s in rows), key=lambda r: -r[1])


_CACHE: OrderedDict[tuple[Any, ...], StudyImportances] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def study_importances(
    session: Session, study_id: int, *, scale: Scale = "log", bins: int = 16, max_trials: int = 20_000
) -> StudyImportances:
    """Gain importances over a study's complete trials (every k-th past ``max_trials``).

    The cost is decomposed on a log scale by default: costs span decades (an aborted flight pays a
    penalty), and on a linear scale the few penalties would be all the variance there is. Kept
    per (study, complete trials, arguments) while nothing finishes (complete trials are final).

    Raises:
        StudyNotFound: no such study.
        FieldError: too few complete trials for ``bins`` (names ``bins``).
    """
    head = queries.convergence_head(session, study_id)
    if head is None:
        raise StudyNotFound(f"study {study_id} not found")
    key = (head.id, head.created_at, int(head.n_complete), scale, bins, max_trials)
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    every = max(1, math.ceil(int(head.n_complete) / max_trials))
    rows = queries.complete_gains(session, study_id, every=every)
    if len(rows) < 2 * bins:
        raise FieldError(
            "bins",
            f"{len(rows)} complete trials are too few for {bins} bins (need {2 * bins}); wait for more",
        )
    x = np.asarray([r[1] for r in rows], dtype=float)
    cost = np.asarray([r[0] for r in rows], dtype=float)
    y = np.log(np.maximum(cost, 1e-300)) if scale == "log" else cost
    value = StudyImportances(first_order_shares(x, y, bins), scale, len(rows), int(head.n_complete))
    with _CACHE_LOCK:
        _CACHE[key] = value
        while len(_CACHE) > 32:
            _CACHE.popitem(last=False)
    return value
