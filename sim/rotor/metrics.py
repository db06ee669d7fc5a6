"""Error metrics of the rotor surrogate (paper Table 1: SMAPE, RMSE, MAE).

SMAPE here is the symmetric mean absolute percentage error

    SMAPE = 100 % * mean_i 2 |yhat_i - y_i| / (|y_i| + |yhat_i|),

where terms with y_i = yhat_i = 0 exactly (0 RPM, or both models outside the
propulsive state) are skipped, because their ratio is 0/0 and both models
agree exactly. A term with y_i = 0 but yhat_i != 0 (or the reverse) counts
as 200 %.
"""

from __future__ import annotations

import numpy as np


def smape(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """SMAPE [%] over the terms that are not both exactly zero (NaN if all are).

    Raises:
        ValueError: if the shapes differ.
    """
    y, p = np.asarray(y_true, dtype=float), np.asarray(y_pred, dtype=float)
    if y.shape != p.shape:
        raise ValueError(f"y_pred: shape {p.shape} differs from y_true {y.shape}")
    keep = ~((y == 0.0) & (p == 0.0))
    if not np.any(keep):
        return float("nan")
    y, p = y[keep], p[keep]
    return float(100.0 * np.mean(2.0 * np.abs(p - y) / (np.abs(y) + np.abs(p))))


def rmse(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Root mean square error, in the units of y."""
    d = np.asarray(y_pred, dtype=float) - np.asarray(y_true, dtype=float)
    return float(np.sqrt(np.mean(d * d)))


def mae(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean absolute error, in the units of y."""
    return float(np.mean(np.abs(np.asarray(y_pred, dtype=float) - np.asarray(y_true, dtype=float))))


def error_report(
    truth: dict[str, np.ndarray], pred: dict[str, np.ndarray], keys: tuple[str, ...] = ("T", "Q", "P")
) -> dict[str, dict[str, float]]:
    """SMAPE [%], RMSE and MAE per output, plus "overall" (SMAPE over all keys' terms pooled).

    Returns:
        {"smape_pct": {key: .., "overall": ..}, "rmse": {key: ..}, "mae": {key: ..}}.
    """
    out: dict[str, dict[str, float]] = {"smape_pct": {}, "rmse": {}, "mae": {}}
    for k in keys:
        out["smape_pct"][k] = smape(truth[k], pred[k])
        out["rmse"][k] = rmse(truth[k], pred[k])
        out["mae"][k] = mae(truth[k], pred[k])
    y = np.concatenate([np.ravel(truth[k]) for k in keys])
    p = np.concatenate([np.ravel(pred[k]) for k in keys])
    out["smape_pct"]["overall"] = smape(y, p)
    return out
